"""Who may use the dashboard, and what is not HTTP: a real server on 127.0.0.1 (port 0) and
the real `eva` command, probed with urllib, http.client and raw sockets. On loopback every
request needs the token (any local account reaches 127.0.0.1), the printed URL logs a
browser in with a cookie, weak tokens are refused, and a garbage line or a TLS handshake
gets one log line, never a traceback."""

import base64
import hashlib
import http.client
import json
import logging
import re
import socket
import ssl
import subprocess
import sys
import threading
import time
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pytest
from eva_cli import start_demo_dashboard, threads_since
from test_dashboard import Client, get, post_command, printed_url

from app.dashboard import MAX_CONNECTIONS, REQUEST_TIMEOUT_S, Dashboard, DashboardError
from app.status import Person, StatusBoard, thumbnail
from hardware.protocols import Frame

EVA = Path(sys.executable).with_name("eva")
PRIVATE = ["", "frame.jpg", "people/0.jpg", "api/status", "api/dashboard", "chart.svg"]
SECURITY = {
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-store",
}


@pytest.fixture
def board():
    """A board with a frame and one enrolled face: what a stranger must not see."""
    board = StatusBoard()
    board.frame(Frame(t=0.0, image=np.full((480, 640, 3), 90, np.uint8), index=0), "main")
    board.set_people([Person("Ada", thumbnail(np.full((120, 100, 3), 128, np.uint8)))])
    return board


@pytest.fixture
def dash(board):
    with Dashboard(board, port=0) as dash:
        yield dash


def raw(dash: Dashboard, data: bytes) -> bytes:
    """What the server answers to `data` on a fresh connection, up to its close."""
    with socket.create_connection(("127.0.0.1", dash.port), timeout=REQUEST_TIMEOUT_S + 20) as s:
        s.sendall(data)
        reply = b""
        while chunk := s.recv(65536):
            reply += chunk
    return reply


def status_of(dash: Dashboard, path: str, headers: dict | None = None) -> int:
    """The status of GET /`path`, its body unread (the stream's never ends)."""
    connection = http.client.HTTPConnection("127.0.0.1", dash.port, timeout=5)
    try:
        connection.request("GET", "/" + path, headers=headers or {})
        return connection.getresponse().status
    finally:
        connection.close()


def login(dash: Dashboard) -> http.client.HTTPResponse:
    """The printed URL opened as a browser opens it: the reply, not followed."""
    connection = http.client.HTTPConnection("127.0.0.1", dash.port, timeout=5)
    connection.request("GET", urlsplit(dash.url)._replace(scheme="", netloc="").geturl())
    reply = connection.getresponse()
    reply.read()
    connection.close()
    return reply


def client_hello() -> bytes:
    """A real TLS ClientHello, as a browser sends to https://127.0.0.1:port/ (built in memory)."""
    context = ssl.create_default_context()
    context.check_hostname, context.verify_mode = False, ssl.CERT_NONE
    outgoing = ssl.MemoryBIO()
    tls = context.wrap_bio(ssl.MemoryBIO(), outgoing, server_hostname="localhost")
    with pytest.raises(ssl.SSLWantReadError):
        tls.do_handshake()
    hello = outgoing.read()
    assert hello[:3] == b"\x16\x03\x01" and hello[5] == 1  # handshake record, ClientHello
    return hello


# -- the token ----------------------------------------------------------------------------


def test_loopback_without_the_token_is_401_and_no_command_reaches_the_board(dash, board):
    base = f"http://127.0.0.1:{dash.port}/"
    for path in [*PRIVATE, "stream.mjpg", "nowhere"]:
        assert status_of(dash, path) == 401, path
    assert (
        get(base + "api/command", {"Content-Type": "application/json"}, b'{"text": "stop"}')[0]
        == 401
    )
    for wrong in [
        {"Authorization": "Bearer not-the-token-1234567"},
        {"Authorization": "Bearer " + " " * 16},
        {"Cookie": f"{dash.cookie}={dash.token[:-1]}{'y' if dash.token[-1] == 'x' else 'x'}"},
        {"Cookie": f"eva_token_{dash.port + 1}={dash.token}"},  # another port's cookie name
    ]:
        assert status_of(dash, "stream.mjpg", wrong) == 401, wrong
    assert status_of(dash, f"api/status?token={dash.token.upper()}x") == 401
    assert list(board.due(0.0)) == []  # the refused posts queued nothing
    code, headers, body = get(base)
    assert code == 401 and headers.get_content_type() == "text/plain"
    assert "open the address Eva printed on its terminal" in body.decode()
    assert headers["WWW-Authenticate"].startswith("Bearer")
    assert dash.token not in body.decode()


def test_with_the_token_the_page_frames_faces_api_and_commands_answer(dash, board):
    client = Client(dash)
    for path in PRIVATE:
        assert client.get(path)[0] == 200, path
    base = f"http://127.0.0.1:{dash.port}/"
    assert get(f"{base}api/status?token={dash.token}")[0] == 200
    code, _, body = post_command(client, "stop")
    assert code == 202 and json.loads(body) == {"accepted": "stop"}
    assert [command.text for _, command in board.due(0.0)] == ["stop"]


def test_the_printed_url_logs_a_browser_in_with_a_cookie_and_leaves_the_address_bar(dash, board):
    token = parse_qs(urlsplit(dash.url).query)["token"]
    assert token == [dash.token] and len(dash.token) >= 16
    reply = login(dash)
    assert reply.status == 303 and reply.headers["Location"] == "/"
    cookie = reply.headers["Set-Cookie"]
    name_value, *attributes = [part.strip() for part in cookie.split(";")]
    assert name_value == f"{dash.cookie}={dash.token}"
    assert set(attributes) == {"HttpOnly", "SameSite=Strict", "Path=/"}
    jar = {"Cookie": name_value}
    base = f"http://127.0.0.1:{dash.port}/"
    code, headers, page = get(base, jar)
    assert code == 200 and headers.get_content_type() == "text/html" and b'id="view"' in page
    assert "Set-Cookie" not in headers
    assert get(base + "frame.jpg", jar)[0] == 200
    assert get(base + "people/0.jpg", jar)[0] == 200
    json_post = {**jar, "Content-Type": "application/json", "Origin": base.rstrip("/")}
    assert get(base + "api/command", json_post, b'{"text": "stop"}')[0] == 202
    assert len(list(board.due(0.0))) == 1


@pytest.mark.parametrize(
    "token, says",
    [
        (" " * 16, "it holds a space"),
        ("x" * 15, "at least 16 characters; it has 15"),
        ("", "at least 16 characters; it has 0"),
        ("a long enough token with spaces", "it holds a space"),
        ("tab\tseparated-long-token", r"it holds whitespace '\t'"),
        ("long-enough-token-\u00e9", "it holds '\u00e9'"),
        ("long-enough;token=cookie", "it holds ';'"),
    ],
    ids=["16 spaces", "15 chars", "empty", "spaces", "tab", "non-ASCII", "cookie syntax"],
)
def test_a_weak_or_unsendable_token_is_refused_saying_why(board, token, says):
    with pytest.raises(DashboardError, match=re.escape(says)) as refused:
        Dashboard(board, port=0, token=token).start()
    assert "dashboard.token" in str(refused.value)


def test_a_good_configured_token_is_the_one_asked_for(board):
    token = "Ada-Lovelace_1815.12~10"
    with Dashboard(board, port=0, token=token) as dash:
        assert dash.url.endswith(f"?token={token}")
        base = f"http://127.0.0.1:{dash.port}/"
        assert get(base + "api/status", {"Authorization": f"Bearer {token}"})[0] == 200
        assert get(base + "api/status", {"Authorization": "Bearer " + "x" * 23})[0] == 401


def test_every_answer_carries_the_security_headers(dash):
    client = Client(dash)
    answers = {path: client.get(path) for path in PRIVATE}
    answers["401"] = get(f"http://127.0.0.1:{dash.port}/api/status")
    answers["404"] = client.get("nowhere")
    with client.open("stream.mjpg") as stream:
        answers["stream"] = (stream.status, stream.headers, b"")
    for what, (_, headers, _) in answers.items():
        for name, value in SECURITY.items():
            assert headers[name] == value, (what, name)
        policy = headers["Content-Security-Policy"]
        assert policy is not None and policy == answers[""][1]["Content-Security-Policy"]
    login_headers = login(dash).headers
    assert all(login_headers[name] == value for name, value in SECURITY.items())
    refused = raw(dash, b"GET / HTTP/1.1\r\nX: " + b"a" * 70000 + b"\r\n\r\n").decode("latin-1")
    assert refused.startswith("HTTP/1.0 431") and "X-Frame-Options: DENY" in refused


def test_the_page_policy_runs_its_own_script_and_style_and_nothing_else(dash):
    _, headers, body = Client(dash).get()
    policy = dict(
        part.strip().split(" ", 1) for part in headers["Content-Security-Policy"].split(";")
    )
    page = body.decode()
    for tag in ("script", "style"):
        inline = re.findall(rf"<{tag}>(.*?)</{tag}>", page, re.DOTALL)
        assert len(inline) == 1, tag
        digest = base64.b64encode(hashlib.sha256(inline[0].encode()).digest()).decode()
        assert policy[f"{tag}-src"] == f"'sha256-{digest}'"
    assert policy["default-src"] == "'none'" and policy["frame-ancestors"] == "'none'"
    assert policy["img-src"] == policy["connect-src"] == "'self'"
    assert "unsafe" not in headers["Content-Security-Policy"]
    markup = re.sub(r"<script>.*</script>", "", page, flags=re.DOTALL)
    assert not re.search(r"\s(style|on[a-z]+)=", markup)  # no inline style or handler


# -- what is not HTTP ---------------------------------------------------------------------

MALFORMED = {
    "garbage line": (b"\x00\xff\x13 garbage \x1b[2J\r\n\r\n", "400"),
    "TLS ClientHello": (None, ""),  # built by client_hello(); the connection is closed
    "bad version": (b"GET / HTTP/9.9\r\n\r\n", "505"),
    "not a version": (b"GET / HTTX/1.1\r\n\r\n", "400"),
    "four words": (b"GET /?token=%s and more HTTP/1.1\r\n\r\n", "HTTP/1.0 400"),
    "long request line": (b"GET /" + b"a" * 70000 + b" HTTP/1.1\r\n\r\n", "HTTP/1.0 414"),
    "long header": (b"GET / HTTP/1.1\r\nX: " + b"a" * 70000 + b"\r\n\r\n", "HTTP/1.0 431"),
    "too many headers": (b"GET / HTTP/1.1\r\n" + b"X: a\r\n" * 200 + b"\r\n", "HTTP/1.0 431"),
}


def payload(name: str, dash: Dashboard) -> bytes:
    data, _ = MALFORMED[name]
    return client_hello() if data is None else data.replace(b"%s", dash.token.encode())


def dashboard_warnings(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.name == "app.dashboard" and r.levelno >= 30]


@pytest.mark.parametrize("name", MALFORMED)
def test_a_malformed_request_gets_its_answer_and_one_log_line(dash, capfd, caplog, name):
    caplog.set_level(logging.DEBUG, logger="app.dashboard")
    reply = raw(dash, payload(name, dash)).decode("latin-1")
    assert reply.startswith(MALFORMED[name][1])
    if name == "TLS ClientHello":
        assert reply == ""
    [line] = dashboard_warnings(caplog)
    message = line.getMessage()
    assert message.startswith("dashboard: refused a ") and "\n" not in message
    assert "\x1b" not in message and "\x00" not in message  # shown escaped, not obeyed
    assert len(message) < 250 and dash.token not in caplog.text
    assert not any(record.exc_info for record in caplog.records)
    assert "Traceback" not in caplog.text and "Traceback" not in capfd.readouterr().err
    assert Client(dash).get("api/status")[0] == 200  # the dashboard serves on


def test_twenty_one_probes_are_twenty_one_lines_not_a_page_of_tracebacks(dash, capfd, caplog):
    """The issue's count: 21 such requests printed 526 lines before any authentication."""
    names = list(MALFORMED)
    for k in range(21):
        raw(dash, payload(names[k % len(names)], dash))
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception occurred" not in err
    assert len(dashboard_warnings(caplog)) == 21


def test_an_https_client_is_refused_in_words(dash, caplog):
    context = ssl.create_default_context()
    context.check_hostname, context.verify_mode = False, ssl.CERT_NONE
    with socket.create_connection(("127.0.0.1", dash.port), timeout=REQUEST_TIMEOUT_S + 20) as s:
        with pytest.raises((ssl.SSLError, ConnectionError)):
            context.wrap_socket(s, server_hostname="localhost")
    assert "speaks http://, not https://" in dashboard_warnings(caplog)[0].getMessage()


def test_a_client_that_sends_nothing_is_closed_and_frees_its_thread(board, caplog, monkeypatch):
    monkeypatch.setattr("app.dashboard.REQUEST_TIMEOUT_S", 1.0)  # the deadline, not 10 s
    monkeypatch.setattr("app.dashboard._Handler.timeout", 1.0)  # the socket's, set at import
    before = set(threading.enumerate())
    dash = Dashboard(board, port=0).start()
    try:
        address = ("127.0.0.1", dash.port)
        with socket.create_connection(address, timeout=REQUEST_TIMEOUT_S + 20) as s:
            assert s.recv(1) == b""  # closed by the server, unanswered
    finally:
        dash.stop()  # waits for every request thread: it returns, so none is held
    assert threads_since(before) == []
    assert dashboard_warnings(caplog) == []  # an idle client is no error to report


def test_a_request_sent_a_byte_at_a_time_is_cut_at_the_deadline(board, caplog, monkeypatch):
    """Each byte would reset the socket's timeout: the whole request has a deadline."""
    monkeypatch.setattr("app.dashboard.REQUEST_TIMEOUT_S", 1.0)
    dash = Dashboard(board, port=0).start()
    try:
        with socket.create_connection(("127.0.0.1", dash.port), timeout=10) as s:
            request = f"GET /api/status?token={dash.token} HTTP/1.0\r\nX-Slow: "
            s.sendall(request.encode())
            cut = False
            for _ in range(40):  # 4 s of a byte every 0.1 s, well past the 1 s deadline
                time.sleep(0.1)
                try:
                    s.sendall(b"a")
                except OSError:
                    cut = True
                    break
            s.settimeout(2)
            cut = cut or s.recv(1) == b""
        assert cut, "the slow request was still held after 4 s"
        warned = [r for r in dashboard_warnings(caplog) if "not sent within" in r.getMessage()]
        assert len(warned) == 1
        assert Client(dash).get("api/status")[0] == 200  # a prompt request is answered
    finally:
        dash.stop()


def test_a_flood_of_idle_connections_takes_at_most_max_connections_threads(board, caplog):
    """Anyone on the machine can open connections, token or not: beyond MAX_CONNECTIONS
    they are closed at once, said in one line, and the dashboard answers again after."""
    before = set(threading.enumerate())
    dash = Dashboard(board, port=0).start()
    idle = [socket.create_connection(("127.0.0.1", dash.port)) for _ in range(MAX_CONNECTIONS)]
    try:
        extra = [socket.create_connection(("127.0.0.1", dash.port)) for _ in range(8)]
        for s in extra:
            s.settimeout(5)
            assert s.recv(1) == b""  # closed unheard, not given a thread
            s.close()
        assert len(threads_since(before)) <= 1 + MAX_CONNECTIONS  # + the server's
        warned = [r for r in dashboard_warnings(caplog) if "are open" in r.getMessage()]
        assert len(warned) == 1
        for s in idle:
            s.close()
        # Each idle thread ends when it reads the close: on a busy machine that takes a while.
        deadline = time.monotonic() + 10
        while len(threads_since(before)) > 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert Client(dash).get("api/status")[0] == 200  # their threads ended: room again
    finally:
        for s in idle:
            s.close()
        dash.stop()
    assert threads_since(before) == []


def test_a_non_ascii_request_line_is_answered_without_a_traceback(dash, capfd, caplog):
    reply = raw(dash, "GET /caf\u00e9/\u263a HTTP/1.0\r\n\r\n".encode())
    assert reply.startswith(b"HTTP/1.0 401")
    line = f"GET /\u00e9?token={dash.token} HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n"
    reply = raw(dash, line.encode())
    assert reply.startswith(b"HTTP/1.0 404")
    assert "Traceback" not in capfd.readouterr().err + caplog.text


# -- the real command ---------------------------------------------------------------------


def test_eva_demo_prints_a_url_with_the_token_and_only_that_url_opens_it(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    process = start_demo_dashboard(data)
    try:
        url = printed_url(process)
        parts = urlsplit(url)
        assert parts.hostname == "127.0.0.1" and parts.path == "/"
        [token] = parse_qs(parts.query)["token"]
        assert len(token) >= 16
        base = f"http://127.0.0.1:{parts.port}/"
        assert get(base + "api/status")[0] == 401
        connection = http.client.HTTPConnection("127.0.0.1", parts.port, timeout=5)
        connection.request("GET", f"/?{parts.query}")
        reply = connection.getresponse()
        assert reply.status == 303 and "HttpOnly" in reply.headers["Set-Cookie"]
        jar = {"Cookie": reply.headers["Set-Cookie"].split(";")[0]}
        assert get(base, jar)[0] == 200
        goodbye = {**jar, "Content-Type": "application/json"}
        assert get(base + "api/command", goodbye, b'{"text": "goodbye"}')[0] == 202
        assert process.wait(60) == 0  # the goodbye, posted with the cookie, ends the demo
    finally:
        if process.poll() is None:
            process.kill()
        process.wait()


def test_a_configured_token_of_spaces_is_refused_where_the_file_is_read(tmp_path):
    """The configuration names the file and the key and eva run exits 2 before starting
    anything, like any other value out of range."""
    config = tmp_path / "eva.toml"
    config.write_text('[dashboard]\ntoken = "                "\n')
    run = subprocess.run(
        [str(EVA), "run", "--config", str(config), "--sim", "--dashboard", "--port", "0"]
        + ["--data-dir", str(tmp_path / "data")],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert run.returncode == 2
    assert run.stderr.startswith(f"eva: {config}: dashboard.token may hold only letters")
    assert "it holds a space" in run.stderr
    assert "Traceback" not in run.stderr and "dashboard at" not in run.stderr
    assert not (tmp_path / "data").exists() or not any((tmp_path / "data").iterdir())
