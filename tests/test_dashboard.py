"""The dashboard over HTTP, fed by a real simulated session: status, stream, chart, commands,
token, paths outside the page, a port in use, and no thread left behind. Who may come in,
and what is not HTTP, are tested in tests/bad_input/test_dashboard_access.py."""

from __future__ import annotations

import contextlib
import io
import json
import queue
import subprocess
import threading
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest
from eva_cli import threads_since

from app.config import load_config, set_value
from app.dashboard import HIGHLIGHT, MAX_STREAMS, Dashboard, DashboardError, highlight
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.status import Person, StatusBoard, thumbnail
from hardware.protocols import Frame
from speech.command_file import TimedCommand
from speech.commands import english

STATUS_KEYS = {"state", "fps", "latency_ms", "head", "last_utterance", "people"}


@contextlib.contextmanager
def simulated_session(board: StatusBoard, max_s: float = 120.0, data=None):
    """A paced simulated session in a thread, feeding `board`; ends with goodbye on exit.
    `data`: the data directory (its enrolled people show on the dashboard)."""
    config = load_config(None)
    set_value(config, "speaker.kind", "transcript")
    set_value(config, "objects.depth", "none")  # no table: nothing to train at start
    built = build(config, simulated=True, data=data)
    session = SimulatedSession(
        built.robot,
        built.world,
        english(),
        CommandSchedule([]),
        paced=True,
        max_s=max_s,
        status=board,
    )
    thread = threading.Thread(target=_quietly(session.run), daemon=True)
    thread.start()
    try:
        yield session
    finally:
        if not board.closed:
            with contextlib.suppress(ValueError):
                board.submit("goodbye")
        thread.join(timeout=20)


def _quietly(run):
    def quiet():
        with contextlib.redirect_stdout(io.StringIO()):
            run()

    return quiet


def get(url: str, headers: dict | None = None, data: bytes | None = None):
    """(status, headers, body) of a request; HTTP errors are answers, not exceptions."""
    request = urllib.request.Request(url, data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=5) as reply:
            return reply.status, reply.headers, reply.read()
    except urllib.error.HTTPError as err:
        return err.code, err.headers, err.read()


class Client:
    """Requests to one dashboard on 127.0.0.1 with its token (a Bearer header)."""

    def __init__(self, dash: Dashboard):
        self.base = f"http://127.0.0.1:{dash.port}/"
        self.auth = {"Authorization": f"Bearer {dash.token}"}

    def get(self, path: str = "", headers: dict | None = None, data: bytes | None = None):
        return get(self.base + path, {**self.auth, **(headers or {})}, data)

    def open(self, path: str):
        """The reply of `path` for reading as it streams."""
        request = urllib.request.Request(self.base + path, headers=self.auth)
        return urllib.request.urlopen(request, timeout=5)


def post_command(client: Client, text, headers: dict | None = None):
    head = {"Content-Type": "application/json", **(headers or {})}
    return client.get("api/command", head, json.dumps({"text": text}).encode())


def printed_url(process: subprocess.Popen, timeout: float = 120.0) -> str:
    """The URL an `eva ... --dashboard` child prints on its stderr (text mode); the rest of
    its stderr is drained in a thread, so the child never blocks on a full pipe."""
    found: queue.Queue = queue.Queue()

    def read() -> None:
        for line in process.stderr:
            if line.startswith("eva: dashboard at "):
                found.put(line.split(" at ", 1)[1].strip())
        found.put(None)

    threading.Thread(target=read, daemon=True).start()
    url = found.get(timeout=timeout)
    assert url, "the child ended without printing its dashboard URL"
    return url


def wait_for(predicate, timeout: float = 10.0, what: str = "the condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"{what} did not come within {timeout} s")


def status(client: Client) -> dict:
    code, _, body = client.get("api/status")
    assert code == 200
    return json.loads(body)


def read_parts(client: Client, count: int) -> list[bytes]:
    """The first `count` JPEGs of the MJPEG stream."""
    parts = []
    with client.open("stream.mjpg") as reply:
        assert reply.headers.get_content_type() == "multipart/x-mixed-replace"
        while len(parts) < count:
            line = reply.readline()
            if line.lower().startswith(b"content-length:"):
                length = int(line.split(b":")[1])
                reply.readline()
                parts.append(reply.read(length))
    return parts


@pytest.fixture(scope="module")
def live():
    """A dashboard on loopback showing a paced simulated session."""
    board = StatusBoard()
    with simulated_session(board) as session, Dashboard(board, port=0) as dash:
        wait_for(lambda: board.snapshot().frame_index > 10, 20, "the session's first frames")
        yield session, board, Client(dash)


def test_status_has_exactly_the_issue_fields_and_a_live_frame_rate(live):
    _, _, client = live
    doc = status(client)
    assert set(doc) == STATUS_KEYS
    assert isinstance(doc["state"], str) and doc["state"] in {"main", "follow_face", "response"}
    assert set(doc["head"]) == {"pan", "tilt"}
    assert all(isinstance(doc["head"][k], float) for k in ("pan", "tilt"))
    # Paced to real time: about the simulated camera's 30 Hz, not the lockstep's thousands.
    assert 10.0 < doc["fps"] < 45.0
    assert doc["latency_ms"] == 0.0  # nothing follows yet, so nothing waits for a decision
    assert isinstance(doc["people"], list)


def test_typed_command_reaches_the_chart_as_if_spoken(live):
    session, _, client = live
    code, _, body = post_command(client, "  follow me ")
    assert code == 202 and json.loads(body) == {"accepted": "follow me"}
    doc = wait_for(lambda: (d := status(client))["state"] == "follow_face" and d)
    heard = doc["last_utterance"]
    assert heard["text"] == "follow me"
    assert heard["intent"] == {"name": "follow", "slots": {}}
    assert heard["confidence"] == 1.0 and heard["alternatives"] == []
    assert heard["reply"]
    assert any(c["text"] == "follow me" for c in session.log.commands)

    start = status(client)["head"]
    wait_for(lambda: status(client)["head"] != start)  # the head moves while it follows
    # Capture to follow decision: measured, and far below a frame period on a paced loop.
    assert 0.0 < wait_for(lambda: status(client)["latency_ms"]) < 1000.0

    code, _, _ = post_command(client, "look left")
    assert code == 202
    doc = wait_for(lambda: (d := status(client))["state"] == "main" and d)
    assert doc["last_utterance"]["intent"] == {"name": "look", "slots": {"direction": "left"}}


def test_bad_commands_get_one_clear_error_and_the_session_runs_on(live):
    _, _, client = live
    for text, says in [
        ("", "empty"),
        ("follow\nme", "control character"),
        ("\udfff follow me", "lone surrogate"),  # drawn as heard, it crashed the session
        ("x" * 300, "than 200"),  # the limit, named
        (42, "expected text"),
    ]:
        code, _, body = post_command(client, text)
        assert code == 400, text
        assert says in json.loads(body)["error"]
    code, _, body = client.get("api/command", {"Content-Type": "application/json"}, b"{nope")
    assert code == 400 and "not JSON" in json.loads(body)["error"]
    # A form post (what a foreign page can send unasked) is refused.
    code, _, _ = client.get("api/command", {"Content-Type": "text/plain"}, b'{"text": "stop"}')
    assert code == 415
    code, _, _ = post_command(client, "stop", {"Origin": "http://evil.example"})
    assert code == 403
    before = status(client)
    time.sleep(0.3)
    assert status(client)["fps"] > 10 and before["state"] == status(client)["state"]


def test_stream_shows_moving_annotated_frames(live):
    _, _, client = live
    parts = read_parts(client, 3)
    images = [cv2.imdecode(np.frombuffer(p, np.uint8), cv2.IMREAD_COLOR) for p in parts]
    assert all(image.shape == (480, 640, 3) for image in images)
    assert np.abs(images[0].astype(int) - images[-1].astype(int)).mean() > 0.1
    code, headers, body = client.get("frame.jpg")
    assert code == 200 and headers.get_content_type() == "image/jpeg" and body[:2] == b"\xff\xd8"


@pytest.mark.parametrize("graphviz", [True, False], ids=["graphviz", "without-graphviz"])
def test_chart_highlights_the_current_state(live, monkeypatch, tmp_path, graphviz):
    import shutil

    if graphviz and shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed (apt-get install graphviz)")
    if not graphviz:
        monkeypatch.setenv("PATH", str(tmp_path))  # no dot on this PATH
    _, _, client = live
    code, headers, body = client.get("chart.svg?state=main")
    assert code == 200 and headers.get_content_type() == "image/svg+xml"
    svg = body.decode()
    main = svg[svg.index("<title>main</title>") :]
    assert HIGHLIGHT in main[: main.index("</g>")]
    assert svg.count(HIGHLIGHT) == 1
    # An unknown state falls back to the live one instead of echoing the query.
    code, _, body = client.get("chart.svg?state=<script>")
    assert code == 200 and b"<script>" not in body and HIGHLIGHT.encode() in body


def test_highlight_touches_only_the_named_node():
    svg = (
        '<g id="node2" class="node">\n<title>main</title>\n<path fill="white"/></g>'
        '<g id="node3" class="node">\n<title>end</title>\n<path fill="white"/></g>'
    )
    out = highlight(svg, "end")
    assert out.count(HIGHLIGHT) == 1 and out.index(HIGHLIGHT) > out.index("<title>end")


def test_page_is_self_contained(live):
    _, _, client = live
    code, headers, body = client.get()
    assert code == 200 and headers.get_content_type() == "text/html"
    page = body.decode()
    for part in ('src="stream.mjpg"', 'id="chart"', 'id="heard"', 'id="people"', 'id="command"'):
        assert part in page
    assert "http://" not in page and "https://" not in page and "//cdn" not in page


def test_people_and_their_thumbnails(live):
    _, board, client = live
    face = np.full((120, 100, 3), 128, np.uint8)
    board.set_people([Person("Ada", thumbnail(face)), Person("Grace")])
    assert status(client)["people"] == ["Ada", "Grace"]
    code, headers, body = client.get("people/0.jpg")
    assert code == 200 and cv2.imdecode(np.frombuffer(body, np.uint8), 1).shape == (96, 96, 3)
    assert client.get("people/1.jpg")[0] == 404  # Grace has no picture
    assert client.get("people/7.jpg")[0] == 404
    code, _, body = client.get("api/dashboard")
    assert json.loads(body)["people"][0] == {"name": "Ada", "thumbnail": "people/0.jpg"}


@pytest.mark.parametrize(
    "path",
    ["etc/passwd", "../app/dashboard.py", "%2e%2e/app", "stream.mjpg/x", "api", "index.html"],
)
def test_paths_outside_the_page_are_404(live, path):
    _, _, client = live
    code, _, body = client.get(path)
    assert code == 404 and b"error" in body


def test_wrong_method_is_405_and_foreign_host_is_403(live):
    _, _, client = live
    assert client.get("api/status", data=b"{}")[0] == 405
    assert client.get("api/status", {"Host": "attacker.example:8080"})[0] == 403
    assert client.get("api/status", {"Host": "localhost:1"})[0] == 200


def test_port_in_use_is_a_clear_error_and_the_first_keeps_serving():
    board = StatusBoard()
    with Dashboard(board, port=0) as first:
        with pytest.raises(DashboardError, match=f"port {first.port} .* already in use"):
            Dashboard(board, port=first.port).start()
        assert Client(first).get("api/status")[0] == 200


def test_bad_port_or_host_is_a_clear_error():
    board = StatusBoard()
    with pytest.raises(DashboardError, match="port 70000 is not a port"):
        Dashboard(board, port=70000).start()
    with pytest.raises(DashboardError, match="cannot resolve host 'no.such.host.invalid'"):
        Dashboard(board, host="no.such.host.invalid", port=0).start()


def test_stop_ends_open_streams_and_leaves_no_thread():
    board = StatusBoard()
    before = set(threading.enumerate())
    dash = Dashboard(board, port=0).start()
    feeding = threading.Event()

    def feed():
        i = 0
        while not feeding.is_set():
            board.frame(_frame(i), "main")
            i += 1
            time.sleep(0.02)

    feeder = threading.Thread(target=feed)
    feeder.start()
    try:
        reply = Client(dash).open("stream.mjpg")
        reply.read(1000)
        started = time.monotonic()
        dash.stop()
        assert time.monotonic() - started < 3.0
        reply.close()
    finally:  # a failure above must not leave the feeder or the server running
        feeding.set()
        feeder.join()
        dash.stop()
    assert threads_since(before) == []


def test_views_beyond_the_limit_are_refused():
    board = StatusBoard()
    board.frame(_frame(0), "main")
    with Dashboard(board, port=0) as dash:
        client = Client(dash)
        views = [client.open("stream.mjpg") for _ in range(MAX_STREAMS)]
        try:
            code, _, body = client.get("stream.mjpg")
            assert code == 503 and b"views are open" in body
            assert client.get("api/status")[0] == 200
        finally:
            for view in views:
                view.close()


def test_board_refuses_bad_commands_and_queues_good_ones():
    board = StatusBoard()
    assert board.submit(" stop  ") == "stop"
    with pytest.raises(ValueError, match="time stamp without a command"):
        board.submit("12.5")
    [(t, command)] = list(board.due(7.0))
    assert t == 7.0 and command == TimedCommand(7.0, "stop", 0)
    for _ in range(20):
        board.submit("hello")
    with pytest.raises(ValueError, match="already waiting"):
        board.submit("hello")
    board.close()
    list(board.due(0.0))
    with pytest.raises(ValueError, match="session has ended"):
        board.submit("hello")


def test_thumbnail_rejects_what_is_no_image():
    with pytest.raises(ValueError, match="thumbnail"):
        thumbnail(np.zeros((0, 0), np.uint8))


def _frame(index: int) -> Frame:
    image = np.full((480, 640, 3), index % 255, np.uint8)
    return Frame(t=index / 30.0, image=image, index=index)


def test_a_typed_command_is_reported_with_its_source():
    board = StatusBoard()
    board.submit("follow me")
    board.submit("stop", source="ros")
    assert [(s, c.text) for s, (_, c) in board.due_with_source(1.0)] == [
        ("typed", "follow me"),
        ("ros", "stop"),
    ]
