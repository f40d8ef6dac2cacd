"""`eva demo` end to end, and the simulated session's repeatability."""

import json
import shutil

import cv2
import pytest
from eva_cli import run_eva

from app.config import load_config, set_value
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from speech.command_file import read_commands
from speech.commands import english

SCRIPTED_STATES = [
    "start", "main",
    "response", "main",  # hello
    "response", "follow_face",  # follow me
    "response", "main",  # stop
    "response", "main",  # look left
    "response", "learn_person", "response", "main",  # learn person Anna
    "response", "who_am_i", "response", "main",  # who am i
    "response", "main",  # look down
    "response", "classify_object", "response", "main",  # what is this
    "response", "end",  # goodbye
]  # fmt: skip


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    result = run_eva("demo", "--report", str(out / "r.json"), "--video", str(out / "demo.mp4"))
    return result, out


def activities(states):
    """The states that do something: a spoken line said again adds only response/main."""
    return [state for state in states if state not in ("response", "main")]


def test_demo_exits_cleanly_with_the_scripted_states(demo_run):
    result, out = demo_run
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "r.json").read_text())
    states, intents = report["states"], [c["intent"] for c in report["commands"] if c["intent"]]
    assert activities(states) == activities(SCRIPTED_STATES)
    assert states[:2] == ["start", "main"] and states[-2:] == ["response", "end"]
    assert len(states) - len(SCRIPTED_STATES) <= 2 * (len(report["commands"]) - len(intents))
    assert report["exit"] == "end"
    assert intents == [
        "hello", "follow", "stop", "look", "learn_person", "who_am_i", "look",
        "classify_object", "goodbye",
    ]  # fmt: skip
    assert "Hello, I am Eva." in report["transcript"]
    assert "Eva: Goodbye!" in result.stdout
    assert "Eva: You are Anna." in result.stdout  # learnt, then recognised
    assert "Eva: This is a mug" in result.stdout  # the object in front of the head


def test_demo_never_follows_the_poster_and_keeps_the_turned_person(demo_run):
    """The head starts facing only a poster; the person turns round for 3 s while followed."""
    result, out = demo_run
    report = json.loads((out / "r.json").read_text())
    people = report["people"]
    assert people["poster_frames"] == 0
    (turn,) = people["turns"]
    assert turn["turned_s"] == pytest.approx(3.0, abs=0.05)
    assert turn["kept_s"] >= 0.9 * turn["turned_s"] and turn["same_person_after"]
    assert "the head never followed the poster" in result.stderr
    # out of the head's reach and the depth camera's view, the person is gone, and Eva says so
    assert report["transcript"].count("I have lost you.") == 1


def test_demo_follows_the_person_and_finds_them_again(demo_run):
    _, out = demo_run
    follow = json.loads((out / "r.json").read_text())["follow"]
    assert follow["centred_fraction"] >= 0.9
    assert follow["times_left_reach"] >= 1  # the scenario really leaves the head's reach
    assert follow["reacquired"] is True
    assert follow["frames"] > 25 * 30  # about 29 s of following at 30 Hz
    assert follow["mean_error_px"] < 0.1 * 640


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_demo_says_its_script_into_the_recogniser(demo_run):
    result, out = demo_run
    heard = json.loads((out / "r.json").read_text())["heard"]
    lines = [h for h in heard if h["attempt"] == 1]
    assert len(lines) == 9 and all(h["attempt"] <= 2 for h in heard)
    understood = [h for h in heard if h["heard"]]
    assert [h["heard"].lower() for h in understood] == [h["said"].lower() for h in lines]
    assert "lines heard as said" in result.stderr


def test_demo_reports_how_fast_stop_preempted_following(demo_run):
    _, out = demo_run
    report = json.loads((out / "r.json").read_text())
    assert report["preempt_ms"] is not None and report["preempt_ms"] > 0


def test_demo_video_has_every_frame(demo_run):
    _, out = demo_run
    report = json.loads((out / "r.json").read_text())
    video = cv2.VideoCapture(str(out / "demo.mp4"))
    frames = int(video.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, image = video.read()
    video.release()
    assert ok and image.shape == (480, 640, 3)
    # One frame per 1/30 s until goodbye (parking afterwards is not filmed).
    assert abs(frames - report["commands"][-1]["t"] * 30) <= 2


def short_session(seed):
    config = load_config(None)
    set_value(config, "sim.seed", seed)
    set_value(config, "speaker.kind", "transcript")
    built = build(config, simulated=True)
    steps = []
    schedule = CommandSchedule(read_commands(["0.5 follow me", "7 goodbye"]).commands)
    session = SimulatedSession(built.robot, built.world, english(), schedule)
    record = session._on_follow_step

    def keep(step):
        record(step)
        steps.append((step.frame_index, step.track.box if step.track else None, step.goal))

    built.robot.on_follow_step = keep
    session.run()
    return steps, session.meter.summary()


def test_simulated_session_is_repeatable_for_a_seed(capsys):
    first, summary_a = short_session(seed=3)
    second, summary_b = short_session(seed=3)
    assert first == second and summary_a == summary_b
    assert len(first) > 150
    other, _ = short_session(seed=4)
    assert other != first  # another room, other noise
