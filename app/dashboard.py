"""The live dashboard: one self-contained page, an MJPEG view, the state chart and a JSON API.

Standard library only (http.server), so it runs on an offline robot. The server
reads a StatusBoard and never touches devices, files or the database; the one
thing it writes is a typed command, which goes through the same line checks as
a command file and then the command language, like a spoken one.

Security: the page shows live video of people, their names and faces, and takes
commands, so it is for the one who started Eva, loopback included (any local account
can reach 127.0.0.1). Every request needs the token (Jupyter's convention): generated
at start unless dashboard.token gives one (16 or more URL-safe characters), printed
in the URL `eva: dashboard at ...?token=...`. Opening that URL sets an HttpOnly,
SameSite=Strict cookie and redirects to the bare address; other clients send
`Authorization: Bearer` or `?token=`. Without it the answer is 401. A cookie belongs
to the host, not the port: the browser sends it to any other server on 127.0.0.1 it
visits too, so another account's local server opened in that browser would see it.
On loopback foreign Host headers (DNS rebinding) and cross-site command posts are
refused. Every answer forbids framing, caching, sniffing and referrers, and the
page's policy lets only its own script and style (by hash) and same-origin images
and requests run. What is not HTTP (a garbage line, an over-long header, a TLS
handshake) gets http.server's error answer (400, 414, 431, 505) or, for TLS, a closed
connection, and one line in the log, never a traceback.
"""

from __future__ import annotations

import base64
import errno
import hashlib
import hmac
import ipaddress
import json
import logging
import math
import re
import secrets
import socket
import socketserver
import sys
import threading
import time
from http import HTTPStatus
from http.cookies import SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

from app.config import token_problem
from app.status import Snapshot, StatusBoard

log = logging.getLogger(__name__)

DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8080
REQUEST_TIMEOUT_S = 10.0  # a client that sends or reads nothing cannot hold a thread for long
STREAM_FPS = 15.0  # the view needs no more, and each frame costs an encode
MAX_STREAMS = 4  # open views at once; more would only take threads from the robot
MAX_CONNECTIONS = 32  # at once, each a thread beside the robot's; more are closed unheard
BOUNDARY = "evaframe"
MAX_BODY = 4096
LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}
HIGHLIGHT = "#ffd54f"


class DashboardError(OSError):
    """The dashboard cannot start (port in use, bad address or token); the message says why."""


def check_token(token: str) -> None:
    """Refuse a token that is short or would not travel unchanged in a URL and a cookie."""
    problem = token_problem(token)
    if problem is not None:
        raise DashboardError(f"dashboard: the token (dashboard.token) {problem}")


def is_loopback(host: str) -> bool:
    """Whether every address `host` names is this machine's loopback."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror as err:
        raise DashboardError(f"dashboard: cannot resolve host {host!r} ({err})") from None
    return all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


class ChartImage:
    """The state chart as SVG (`render_chart`), one copy per highlighted state."""

    def __init__(self, chart_class: type | None = None):
        self.chart_class = chart_class
        self._lock = threading.Lock()
        self._base: str | None = None
        self._by_state: dict[str, str] = {}

    @property
    def states(self) -> set[str]:
        return {state.id for state in self._chart().states}

    def _chart(self) -> type:
        if self.chart_class is None:
            from states.chart import EvaChart

            self.chart_class = EvaChart
        return self.chart_class

    def svg(self, state: str) -> str:
        with self._lock:
            if state not in self._by_state:
                self._by_state[state] = highlight(self._render(), state)
            return self._by_state[state]

    def _render(self) -> str:
        if self._base is None:
            from app.chart_svg import render_chart

            self._base = render_chart(self._chart())
        return self._base


def highlight(svg: str, state: str) -> str:
    """The chart with the node titled `state` filled in the highlight colour."""
    node = re.compile(
        r'(<g id="node\d+" class="node">\s*<title>' + re.escape(state) + r"</title>)(.*?)(</g>)",
        re.DOTALL,
    )

    def fill(match: re.Match) -> str:
        body = re.sub(r'fill="(white|none)"', f'fill="{HIGHLIGHT}"', match.group(2), count=1)
        return match.group(1) + body + match.group(3)

    return node.sub(fill, svg, count=1)


def page_json(snap: Snapshot) -> dict:
    """What the page shows beyond /api/status: CPU, the transcript, the people's pictures."""
    return {
        "status": snap.status_json(),
        "cpu_percent": round(snap.cpu_percent, 1),
        "frame_index": snap.frame_index,
        "jobs": [job.to_json() for job in snap.jobs],
        "seen": None if snap.seen is None else {"label": snap.seen.label, "final": snap.seen.final},
        "heard": [entry.to_json() for entry in reversed(snap.heard)],
        "people": [
            {"name": p.name, "thumbnail": f"people/{i}.jpg" if p.thumbnail_jpeg else None}
            for i, p in enumerate(snap.people)
        ],
    }


class Dashboard:
    """Serves the board at http://host:port/ from its own threads; start() and stop() return."""

    def __init__(
        self,
        board: StatusBoard,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        token: str | None = None,
        chart: ChartImage | None = None,
        stream_fps: float = STREAM_FPS,
    ):
        self.board = board
        self.host = host
        self.port = port
        self.token = token
        self.loopback = True
        self.chart = chart or ChartImage()
        self.stream_fps = stream_fps
        self.stopping = threading.Event()
        self.streams = threading.BoundedSemaphore(MAX_STREAMS)
        self._server: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> Dashboard:
        """Bind and serve in a background thread; DashboardError when it cannot."""
        if self.token is not None:
            check_token(self.token)
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise DashboardError(f"dashboard: port {self.port!r} is not a port (0 to 65535)")
        self.loopback = is_loopback(self.host)
        if self.token is None:
            # Loopback too: every local account can reach 127.0.0.1.
            self.token = secrets.token_urlsafe(24)
        server_class = _Server6 if ":" in self.host else _Server
        try:
            server = server_class((self.host, self.port), _Handler)
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise DashboardError(
                    f"dashboard: port {self.port} on {self.host} is already in use "
                    "(stop the other program or choose another --port)"
                ) from None
            raise DashboardError(
                f"dashboard: cannot listen on {self.host}:{self.port} ({err.strerror or err})"
            ) from None
        server.dashboard = self
        self.port = server.server_address[1]
        self._server = server
        self.stopping.clear()
        self._thread = threading.Thread(
            target=server.serve_forever, kwargs={"poll_interval": 0.2}, name="dashboard"
        )
        self._thread.start()
        return self

    @property
    def url(self) -> str:
        """The page's address with the token (print it for the operator: it logs a browser in)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

    @property
    def cookie(self) -> str:
        """The token cookie's name: one per port, so two Eva on one host keep their own."""
        return f"eva_token_{self.port}"

    def stop(self) -> None:
        """Stop serving, end open streams and wait for every request thread."""
        if self._server is None:
            return
        self.stopping.set()
        self._server.shutdown()
        self._server.server_close()  # joins the request threads (block_on_close)
        self._thread.join()
        self._server = None

    def __enter__(self) -> Dashboard:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class _Server(ThreadingHTTPServer):
    daemon_threads = False  # so stop() can wait for them: no thread outlives the dashboard
    block_on_close = True
    # socketserver's backlog of 5 drops the SYN of a sixth connection made at once (a page
    # loading its parts), which the client sends again only after a second or more.
    request_queue_size = 2 * MAX_CONNECTIONS
    dashboard: Dashboard

    def __init__(self, *args, **kwargs):
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self._last_full_warning = -math.inf
        super().__init__(*args, **kwargs)

    def process_request(self, request, client_address) -> None:
        """A thread per connection, up to MAX_CONNECTIONS: a flood of connections (anyone on
        the machine can open them, token or not) must not take threads without bound."""
        if not self._slots.acquire(blocking=False):
            now = time.monotonic()
            if now - self._last_full_warning > 10.0:  # one line, not one per connection
                self._last_full_warning = now
                log.warning(
                    "dashboard: %d connections are open; closing new ones until some end",
                    MAX_CONNECTIONS,
                )
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def server_bind(self) -> None:
        # HTTPServer would look up the host's full name: a DNS wait on an offline robot.
        socketserver.TCPServer.server_bind(self)
        self.server_name, self.server_port = str(self.server_address[0]), self.server_address[1]

    def handle_error(self, request, client_address) -> None:
        # socketserver prints a traceback per failed request on the operator's terminal.
        err = sys.exc_info()[1]
        gone = isinstance(err, (ConnectionError, TimeoutError))  # the client left: routine
        log.log(
            logging.DEBUG if gone else logging.WARNING,
            "dashboard: a request from %s failed (%s: %s)",
            client_address[0],
            type(err).__name__,
            _clip(str(err)),
        )


class _Server6(_Server):
    address_family = socket.AF_INET6


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    timeout = REQUEST_TIMEOUT_S
    server_version = "Eva"
    sys_version = ""
    error_content_type = "text/plain; charset=utf-8"  # http.server's own refusals
    error_message_format = "%(code)d %(message)s\n%(explain)s\n"

    def handle(self) -> None:
        try:
            first = self.connection.recv(3, socket.MSG_PEEK)
        except OSError as err:  # nothing sent within the timeout, or the client is gone
            log.debug("dashboard: %s closed unheard (%s)", self.client_address[0], err)
            return
        if first[:1] == b"\x16":  # a TLS handshake record: it has no line to wait for
            log.warning(
                "dashboard: refused a TLS handshake from %s (the dashboard speaks http://, "
                "not https://)",
                self.client_address[0],
            )
            return
        # A client that sends its request a byte at a time would reset the socket's
        # timeout at every byte and hold a thread for ever: the whole request line and
        # headers get REQUEST_TIMEOUT_S, then the connection is cut.
        self._deadline = threading.Timer(REQUEST_TIMEOUT_S, self._cut_slow_request)
        self._deadline.daemon = True
        self._deadline.start()
        try:
            super().handle()
        finally:
            self._deadline.cancel()
            self._deadline.join()  # its thread ends with the request's, not after it

    def parse_request(self) -> bool:
        parsed = super().parse_request()  # reads the headers too
        self._deadline.cancel()  # the request is in; a stream may then run for long
        return parsed

    def _cut_slow_request(self) -> None:
        log.warning(
            "dashboard: closed a request from %s not sent within %.0f s",
            self.client_address[0],
            REQUEST_TIMEOUT_S,
        )
        try:
            self.connection.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass  # already gone

    # -- routing -----------------------------------------------------------------------

    def do_GET(self) -> None:
        self._serve("GET")

    def do_POST(self) -> None:
        self._serve("POST")

    def _serve(self, method: str) -> None:
        dash = self.server.dashboard
        url = urlsplit(self.path)
        log.debug("dashboard: %s %s", method, _clip(url.path))  # never the query: the token
        self.query = parse_qs(url.query)
        if not self._authorised(dash):
            self._unauthorised(url.path)
            return
        if dash.loopback and not self._host_allowed(dash):
            self._send_json({"error": "unexpected Host header"}, HTTPStatus.FORBIDDEN)
            return
        if (method, url.path) == ("GET", "/") and "token" in self.query:
            self._log_in(dash)
            return
        routes = {
            ("GET", "/"): self._page,
            ("GET", "/stream.mjpg"): self._stream,
            ("GET", "/frame.jpg"): self._frame,
            ("GET", "/chart.svg"): self._chart,
            ("GET", "/api/status"): self._status,
            ("GET", "/api/dashboard"): self._dashboard,
            ("POST", "/api/command"): self._command,
        }
        route = routes.get((method, url.path))
        if route is None and method == "GET":
            person = re.fullmatch(r"/people/(\d{1,4})\.jpg", url.path)
            if person:
                route = lambda: self._person(int(person.group(1)))  # noqa: E731
        if route is None:
            known = any(path == url.path for _, path in routes)
            status = HTTPStatus.METHOD_NOT_ALLOWED if known else HTTPStatus.NOT_FOUND
            self._send_json({"error": f"no {method} {url.path} here"}, status)
            return
        try:
            route()
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # the browser went away; nothing to tell it
        except Exception:  # one bad request must not stop the dashboard, let alone the robot
            log.exception("dashboard: %s %s failed", method, url.path)
            self._send_json({"error": "internal error"}, HTTPStatus.INTERNAL_SERVER_ERROR)

    # -- checks --------------------------------------------------------------------------

    def _offered_tokens(self) -> list[str]:
        offered = list(self.query.get("token", []))
        auth = self.headers.get("Authorization", "")
        if auth.startswith("Bearer "):
            offered.append(auth[len("Bearer ") :].strip())
        cookie = SimpleCookie()
        try:
            cookie.load(self.headers.get("Cookie", ""))
        except Exception:  # a malformed cookie header is just no token
            return offered
        name = self.server.dashboard.cookie
        if name in cookie:
            offered.append(cookie[name].value)
        return offered

    def _authorised(self, dash: Dashboard) -> bool:
        expected = dash.token.encode()
        return any(hmac.compare_digest(t.encode(), expected) for t in self._offered_tokens())

    def _host_allowed(self, dash: Dashboard) -> bool:
        """On loopback, only loopback names: a foreign page re-pointing its DNS here gets 403."""
        host = self.headers.get("Host", "")
        name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
        name = name.strip("[]")
        return name in LOOPBACK_NAMES or name == dash.host

    # -- endpoints -----------------------------------------------------------------------

    def _unauthorised(self, path: str) -> None:
        words = (
            "Eva's dashboard needs its token: open the address Eva printed on its terminal "
            "at start (eva: dashboard at http://...?token=...)."
        )
        extra = {"WWW-Authenticate": 'Bearer realm="eva"'}
        if path == "/":  # a person at a browser
            self._send(words.encode() + b"\n", "text/plain; charset=utf-8", 401, extra)
        else:
            self._send(json.dumps({"error": words}).encode(), "application/json", 401, extra)

    def _log_in(self, dash: Dashboard) -> None:
        """The printed URL: its token becomes a cookie for the page's own requests (the <img>
        stream among them), and the browser goes on to the bare address, out of its history."""
        cookie = f"{dash.cookie}={dash.token}; HttpOnly; SameSite=Strict; Path=/"
        extra = {"Set-Cookie": cookie, "Location": "/"}
        self._send(b"", "text/plain", HTTPStatus.SEE_OTHER, extra)

    def _page(self) -> None:
        self._send(PAGE.encode(), "text/html; charset=utf-8")

    def _status(self) -> None:
        self._send_json(self.server.dashboard.board.snapshot().status_json())

    def _dashboard(self) -> None:
        self._send_json(page_json(self.server.dashboard.board.snapshot()))

    def _chart(self) -> None:
        dash = self.server.dashboard
        state = self.query.get("state", [""])[0]
        if state not in dash.chart.states:
            state = dash.board.snapshot().state
        self._send(dash.chart.svg(state).encode(), "image/svg+xml")

    def _frame(self) -> None:
        got = self.server.dashboard.board.jpeg()
        if got is None:
            self._send_json({"error": "no frame yet"}, HTTPStatus.SERVICE_UNAVAILABLE)
            return
        self._send(got[1], "image/jpeg")

    def _person(self, index: int) -> None:
        data = self.server.dashboard.board.thumbnail_of(index)
        if data is None:
            self._send_json({"error": f"no picture of person {index}"}, HTTPStatus.NOT_FOUND)
            return
        self._send(data, "image/jpeg")

    def _stream(self) -> None:
        dash = self.server.dashboard
        if not dash.streams.acquire(blocking=False):
            self._send_json(
                {"error": f"{MAX_STREAMS} views are open already"}, HTTPStatus.SERVICE_UNAVAILABLE
            )
            return
        try:
            self._send_frames(dash)
        finally:
            dash.streams.release()

    def _send_frames(self, dash: Dashboard) -> None:
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        self.end_headers()
        index, period, last = -1, 1.0 / dash.stream_fps, 0.0
        while not dash.stopping.is_set() and not dash.board.closed:
            wait = last + period - time.monotonic()
            if wait > 0 and dash.stopping.wait(wait):
                break
            got = dash.board.wait_jpeg(index, timeout=0.5)
            if got is None:
                continue
            index, data = got
            last = time.monotonic()
            head = (
                f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(data)}\r\n\r\n"
            )
            self.wfile.write(head.encode() + data + b"\r\n")
            self.wfile.flush()

    def _command(self) -> None:
        if self.headers.get_content_type() != "application/json":
            # A foreign page can post a form without asking; it cannot post JSON without CORS.
            self._send_json(
                {"error": 'send JSON: {"text": ...}'}, HTTPStatus.UNSUPPORTED_MEDIA_TYPE
            )
            return
        origin = self.headers.get("Origin")
        if origin is not None and urlsplit(origin).netloc != self.headers.get("Host"):
            self._send_json({"error": "cross-site command refused"}, HTTPStatus.FORBIDDEN)
            return
        try:
            length = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            length = -1
        if not 0 < length <= MAX_BODY:
            self._send_json(
                {"error": f"the body must be 1 to {MAX_BODY} bytes"}, HTTPStatus.BAD_REQUEST
            )
            return
        try:
            body = json.loads(self.rfile.read(length))
            text = body["text"] if isinstance(body, dict) else None
            accepted = self.server.dashboard.board.submit(text)
        except (ValueError, KeyError) as err:
            message = str(err) if isinstance(err, ValueError) else 'missing "text"'
            if isinstance(err, json.JSONDecodeError):
                message = f"not JSON ({err.msg})"
            self._send_json({"error": message}, HTTPStatus.BAD_REQUEST)
            return
        self._send_json({"accepted": accepted}, HTTPStatus.ACCEPTED)

    # -- replies -------------------------------------------------------------------------

    def _send_json(self, doc: dict, status: HTTPStatus = HTTPStatus.OK) -> None:
        self._send(json.dumps(doc).encode(), "application/json", status)

    def _send(
        self,
        body: bytes,
        content_type: str,
        status: HTTPStatus = HTTPStatus.OK,
        extra: dict[str, str] | None = None,
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        for name, value in (extra or {}).items():
            self.send_header(name, value)
        self.end_headers()
        self.wfile.write(body)

    def end_headers(self) -> None:
        for name, value in SECURITY_HEADERS.items():  # every answer, http.server's own too
            self.send_header(name, value)
        super().end_headers()

    def send_error(self, code: int, message: str | None = None, explain: str | None = None):
        # http.server echoes the whole bad request line (up to 64 KB) as the reason phrase.
        super().send_error(code, message and _clip(message), explain)

    def log_error(self, format: str, *args) -> None:
        # http.server's refusals (not HTTP, too long): one line each; an idle client is no error.
        idle = any(isinstance(arg, TimeoutError) for arg in args)
        log.log(
            logging.DEBUG if idle else logging.WARNING,
            "dashboard: refused a request from %s: %s",
            self.client_address[0],
            _clip(format % args),
        )

    def log_request(self, code="-", size="-") -> None:
        pass  # _serve logs each request once, without its query


def _clip(text: str, limit: int = 160) -> str:
    """`text` for one log line: no token value, no control characters (a terminal obeys
    them), at most `limit` characters."""
    text = re.sub(r"token=[^&\s'\"]*", "token=...", text)
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Eva</title>
<style>
body{font-family:system-ui,sans-serif;margin:0;background:#f4f4f2;color:#222}
header{background:#263238;color:#fff;padding:.5em 1em;display:flex;gap:1em;align-items:baseline}
header h1{font-size:1.2em;margin:0}
main{display:grid;grid-template-columns:minmax(320px,640px) 1fr;gap:1em;padding:1em}
section{background:#fff;border-radius:6px;padding:.6em .8em;margin-bottom:1em}
h2{font-size:1em;margin:.2em 0 .5em}
#view{width:100%;display:block;background:#000;aspect-ratio:4/3}
#chart{width:100%}
table{border-collapse:collapse}td{padding:.1em .8em .1em 0}
#heard{list-style:none;padding:0;margin:0;max-height:16em;overflow:auto}
#heard li{border-bottom:1px solid #eee;padding:.25em 0}
.alt{color:#777;font-size:.85em}.intent{color:#2e7d32}.none{color:#c62828}.reply{color:#555}
#people{display:flex;flex-wrap:wrap;gap:.6em}
#people figure{margin:0;text-align:center}#people img{width:64px;height:64px;border-radius:4px}
form{display:flex;gap:.5em}#command{flex:1;font-size:1em;padding:.3em}
#result{min-height:1.2em;font-size:.9em;color:#555}
#jobs,#seen{font-size:.9em;color:#555}#seen .final{color:#b26a00;font-weight:bold}
#jobs progress{width:12em;vertical-align:middle;margin:0 .5em}
</style></head><body>
<header><h1>Eva</h1><span>state: <b id="state">?</b></span><span id="conn"></span></header>
<main>
<div>
<section><h2>What Eva sees</h2><img id="view" src="stream.mjpg" alt="camera view">
<div id="seen"></div><div id="jobs"></div></section>
<section><h2>Say something</h2>
<form id="command-form"><input id="command" maxlength="200" autocomplete="off"
 placeholder="follow me, stop, look left, goodbye ..."><button>Send</button></form>
<div id="result"></div></section>
</div>
<div>
<section><h2>State chart</h2><img id="chart" alt="state chart"></section>
<section><h2>Head and loop</h2><table>
<tr><td>pan / tilt</td><td id="head">-</td></tr>
<tr><td>frame rate</td><td id="fps">-</td></tr>
<tr><td>latency</td><td id="latency">-</td></tr>
<tr><td>CPU</td><td id="cpu">-</td></tr></table></section>
<section><h2>Heard</h2><ul id="heard"></ul></section>
<section><h2>People</h2><div id="people"></div></section>
</div>
</main>
<script>
"use strict";
const $ = id => document.getElementById(id);
let shownState = null, shownPeople = null;
function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}
function render(d) {
  const s = d.status;
  $("state").textContent = s.state;
  if (s.state !== shownState) {
    $("chart").src = "chart.svg?state=" + encodeURIComponent(s.state);
    shownState = s.state;
  }
  $("head").textContent = s.head.pan.toFixed(1) + "\\u00b0 / " + s.head.tilt.toFixed(1) + "\\u00b0";
  $("fps").textContent = s.fps.toFixed(1) + " fps";
  $("latency").textContent = s.latency_ms.toFixed(1) + " ms";
  $("cpu").textContent = d.cpu_percent.toFixed(0) + " %";
  $("seen").replaceChildren(...(d.seen ? ["looking at: ",
    el("span", d.seen.final ? "final" : "", d.seen.label)] : []));
  $("jobs").replaceChildren(...d.jobs.map(j => {
    const div = el("div", "job", j.name), bar = el("progress");
    bar.max = Math.max(j.total, 1); bar.value = j.done;
    div.append(bar, j.done + " of " + j.total + (j.what ? " (" + j.what + ")" : ""));
    return div;
  }));
  const heard = $("heard");
  heard.replaceChildren(...d.heard.map(h => {
    const li = el("li");
    li.append(el("b", "", "\\u201c" + h.text + "\\u201d"), " ",
      el("span", "alt", h.confidence.toFixed(2)));
    const intent = h.intent ? h.intent.name + (Object.keys(h.intent.slots).length ?
      " " + JSON.stringify(h.intent.slots) : "") : "not understood";
    li.append(" \\u2192 ", el("span", h.intent ? "intent" : "none", intent));
    if (h.alternatives.length) li.append(el("div", "alt", "or: " + h.alternatives.map(
      a => a.text + " (" + a.confidence.toFixed(2) + ")").join(", ")));
    if (h.reply) li.append(el("div", "reply", "Eva: " + h.reply));
    return li;
  }));
  const key = JSON.stringify(d.people);
  if (key !== shownPeople) {
    shownPeople = key;
    $("people").replaceChildren(...(d.people.length ? d.people.map(p => {
      const f = el("figure");
      if (p.thumbnail) { const i = el("img"); i.src = p.thumbnail; i.alt = p.name; f.append(i); }
      f.append(el("figcaption", "", p.name));
      return f;
    }) : [el("span", "alt", "nobody enrolled yet")]));
  }
}
async function poll() {
  try {
    const r = await fetch("api/dashboard", {cache: "no-store"});
    if (r.ok) { render(await r.json()); $("conn").textContent = ""; }
    else $("conn").textContent = "dashboard answered " + r.status;
  } catch (e) { $("conn").textContent = "disconnected"; }
  setTimeout(poll, 400);
}
$("command-form").addEventListener("submit", async ev => {
  ev.preventDefault();
  const text = $("command").value;
  try {
    const r = await fetch("api/command", {method: "POST",
      headers: {"Content-Type": "application/json"}, body: JSON.stringify({text})});
    const d = await r.json();
    $("result").textContent = r.ok ? "sent: " + d.accepted : d.error;
    if (r.ok) $("command").value = "";
  } catch (e) { $("result").textContent = "could not send: " + e; }
});
poll();
</script></body></html>
"""


def _inline_hash(tag: str) -> str:
    """The CSP source for the page's one inline <tag> element, by the hash of its text."""
    text = PAGE.split(f"<{tag}>", 1)[1].split(f"</{tag}>", 1)[0]
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode() + "'"


# Nothing from elsewhere: the page's own script and style (by hash, so no injected one
# runs), images and requests to this server only, never inside a frame.
CONTENT_SECURITY_POLICY = (
    f"default-src 'none'; script-src {_inline_hash('script')}; "
    f"style-src {_inline_hash('style')}; img-src 'self'; connect-src 'self'; "
    "form-action 'self'; base-uri 'none'; frame-ancestors 'none'"
)
SECURITY_HEADERS = {
    "Content-Security-Policy": CONTENT_SECURITY_POLICY,
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-store",  # frames, thumbnails and names stay out of any cache
}
