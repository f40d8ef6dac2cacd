"""The object model made ready in the background: the head is live while it trains,
"what is this" meanwhile says Eva is still learning, a failure is said where it is asked,
and `eva demo --dashboard` serves its camera and chart while the model still trains."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import urllib.request
from urllib.parse import parse_qs, urlsplit

import pytest
from eva_cli import start_demo_dashboard
from test_dashboard import printed_url

from app.config import Config, set_value
from app.devices import build, session_language
from app.object_models import default_model
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from perception.object_classifier import ModelError
from speech.command_file import TimedCommand
from states.background_model import BackgroundModel, ModelNotReady, WaitGivenUp


def gated(result, gate: threading.Event, steps: int = 3):
    """A load that reports its first step, then waits for `gate` before the rest."""

    def load(progress):
        progress(0, steps, "first")
        if not gate.wait(30):
            raise TimeoutError("the test never opened the gate")
        for k in range(1, steps):
            progress(k, steps, f"step {k}")
        return result

    return load


def test_the_model_is_not_ready_until_loaded_and_watchers_hear_every_step():
    gate, heard = threading.Event(), []
    model = BackgroundModel(gated("the model", gate), background=True)
    model.watch(lambda done, total, what, finished: heard.append((done, total, what, finished)))
    model.start()
    time.sleep(0.05)
    with pytest.raises(ModelNotReady, match=r"still being prepared \(0 of 3\)") as raised:
        model.model()
    assert (raised.value.done, raised.value.total) == (0, 3)
    assert model.loaded() is None and model.error is None
    gate.set()
    assert model.wait(10)
    assert model.model() == "the model" and model.loaded() == "the model"
    assert [h[0] for h in heard] == [0, 1, 2, 2] and heard[-1][3] is True
    assert [h[3] for h in heard[:-1]] == [False, False, False]


def test_a_failed_load_is_raised_where_the_model_is_asked_for():
    def load(progress):
        raise ModelError("mine.skops: no such model file")

    model = BackgroundModel(load, background=True)
    finished = []
    model.watch(lambda *args: finished.append(args[3]))
    assert model.wait(10) and finished == [True]
    assert isinstance(model.error, ModelError)
    with pytest.raises(ModelError, match="mine.skops"):
        model.model()
    assert model.loaded() is None


def test_a_session_nobody_watches_waits_for_the_model_at_start():
    model = BackgroundModel(lambda progress: time.sleep(0.3) or "ready")
    model.start()
    assert model.loaded() == "ready"


def test_a_wait_at_start_given_up_ends_at_once_and_its_watchers_hear_no_more():
    gate, heard = threading.Event(), []
    model = BackgroundModel(gated("the model", gate))  # waited for at start
    model.watch(lambda done, total, what, finished: heard.append((done, finished)))
    threading.Timer(0.3, model.give_up).start()
    with pytest.raises(WaitGivenUp, match=r"stopped before it was ready \(0 of 3 steps"):
        model.start()
    assert model.given_up and heard[-1] == (0, True)
    told = len(heard)
    gate.set()  # the loading goes on, and ends, unheard
    assert model.wait(10) and len(heard) == told


@pytest.mark.usefixtures("sigint_as_at_a_terminal")
def test_ctrl_c_while_the_start_waits_for_the_model_fails_the_start_at_once(tmp_path):
    """The first Ctrl-C of a session only asks it to stop between frames; the start's wait
    for a model that trains (a minute on first use) had no frame to stop at."""
    gate = threading.Event()
    objects = BackgroundModel(gated("never used", gate))
    threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT)).start()
    try:
        transcript, chart = _simulated(tmp_path, objects, [(1.0, "goodbye")])
    finally:
        gate.set()
    assert "main" not in chart.visited and chart.is_terminated
    assert chart.problems == ["object model: stopped before it was ready (0 of 3 steps done)"]


def _simulated(tmp_path, objects: BackgroundModel, script: list[tuple[float, str]]):
    config = Config()
    set_value(config, "speaker.kind", "transcript")
    built = build(config, simulated=True, data=tmp_path / "data")
    built.robot.objects = objects
    schedule = CommandSchedule([TimedCommand(t, text, i + 1) for i, (t, text) in enumerate(script)])
    session = SimulatedSession(built.robot, built.world, session_language(config), schedule)
    chart = session.run()
    return built.robot.speaker.transcript, chart


def test_what_is_this_before_the_model_is_ready_says_so_and_after_it_answers(tmp_path):
    gate = threading.Event()
    trained = default_model(tmp_path / "models", instances=1, views=2)
    objects = BackgroundModel(gated(trained, gate), background=True)  # as if watched
    script = [(0.5, "look down"), (2.0, "what is this"), (6.0, "goodbye")]
    transcript, chart = _simulated(tmp_path, objects, script)
    assert "I am still learning the objects, ask me again in a moment." in transcript
    assert chart.problems == []  # not ready is no problem: it is an answer
    gate.set()
    assert objects.wait(10)
    transcript, _ = _simulated(tmp_path, objects, script)
    assert not any("still learning" in line for line in transcript)
    assert any(line.startswith(("This is a", "I can't find")) for line in transcript)


def _get(url: str, token: str, data: bytes | None = None) -> bytes:
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    with urllib.request.urlopen(urllib.request.Request(url, data, headers), timeout=2) as answer:
        return answer.read()


def test_demo_dashboard_serves_camera_and_chart_while_the_model_still_trains(tmp_path):
    """The real server of `eva demo --dashboard` on an empty data directory: the camera
    view and the chart are served while the object model is still being trained."""
    data = tmp_path / "empty-data"
    data.mkdir()
    started = time.monotonic()
    process = start_demo_dashboard(data)
    try:
        url = urlsplit(printed_url(process))
        base, [token] = f"http://127.0.0.1:{url.port}", parse_qs(url.query)["token"]
        alive = None
        while alive is None and time.monotonic() - started < 60 and process.poll() is None:
            try:
                page = json.loads(_get(base + "/api/dashboard", token))
                frame = _get(base + "/frame.jpg", token) if page["frame_index"] >= 0 else b""
            except OSError:
                time.sleep(0.1)
                continue
            if frame.startswith(b"\xff\xd8") and page["jobs"]:
                alive = (time.monotonic() - started, page)
            time.sleep(0.1)
        assert alive is not None, "no camera frame while the model trained"
        seconds, page = alive
        job = page["jobs"][0]
        assert job["name"] == "preparing the object model" and job["done"] < job["total"]
        chart = _get(base + f"/chart.svg?state={page['status']['state']}", token).decode()
        assert "<svg" in chart and f"<title>{page['status']['state']}</title>" in chart
        print(f"camera and chart served {seconds:.1f} s after start, model at {job}")
        _get(base + "/api/command", token, json.dumps({"text": "goodbye"}).encode())
        assert process.wait(30) == 0
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()
    assert not (data / "objects" / "default.skops").exists()  # training was left, not saved
