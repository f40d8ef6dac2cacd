"""Dashboard figures, measured in one run: what it costs the tracking loop's frame rate
(the board's own per-frame calls, and the same following session watched and not watched
through the dashboard in alternating windows), and how
fast /api/status answers while Eva follows.

    python benchmarks/bench_dashboard.py [--follow-s 30] [--requests 200]

Targets (issue 7): the dashboard costs the loop < 10 % of its frame rate (ratio > 0.90);
/api/status answers within 50 ms while following.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import threading
import time
import urllib.request

import numpy as np

from app.config import load_config, set_value
from app.dashboard import Dashboard
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.status import StatusBoard
from hardware.protocols import Frame, HeadPose
from speech.command_file import TimedCommand
from speech.commands import english
from states.follow_face import FollowStep


def fetch(dash: Dashboard, path: str, timeout: float = 10.0):
    """GET `path` of the dashboard with its token, as a script would send it."""
    request = urllib.request.Request(
        f"http://127.0.0.1:{dash.port}/{path}", headers={"Authorization": f"Bearer {dash.token}"}
    )
    return urllib.request.urlopen(request, timeout=timeout)


class Browser:
    """What an open page costs the server: the MJPEG stream and the page's 0.4 s polling."""

    def __init__(self, dash: Dashboard):
        self.dash = dash
        self.stop = threading.Event()
        self.frames = 0
        self._threads = [threading.Thread(target=f) for f in (self._stream, self._poll)]

    def __enter__(self) -> Browser:
        for thread in self._threads:
            thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        for thread in self._threads:
            thread.join()

    def _stream(self) -> None:
        try:
            with fetch(self.dash, "stream.mjpg", timeout=2) as reply:
                while not self.stop.is_set():
                    line = reply.readline()
                    if not line:
                        return
                    if line.lower().startswith(b"content-length:"):
                        reply.readline()
                        reply.read(int(line.split(b":")[1]))
                        self.frames += 1
        except TimeoutError:
            return  # the session ended: no more frames come

    def _poll(self) -> None:
        while not self.stop.wait(0.4):
            with fetch(self.dash, "api/dashboard") as reply:
                reply.read()


def following_session(follow_s: float, board: StatusBoard | None, paced: bool = False):
    """A session that follows for `follow_s` simulated seconds; (session, follow-step times)."""
    config = load_config(None)
    set_value(config, "speaker.kind", "transcript")
    set_value(config, "objects.depth", "none")  # no table: nothing to train at start
    built = build(config, simulated=True)
    commands = [TimedCommand(1.0, "follow me", 0), TimedCommand(1.0 + follow_s, "goodbye", 0)]
    schedule = CommandSchedule(commands)
    session = SimulatedSession(
        built.robot, built.world, english(), schedule, paced=paced, status=board
    )
    steps: list[float] = []
    inner = built.robot.on_follow_step

    def counted(step) -> None:
        steps.append(time.perf_counter())
        inner(step)

    built.robot.on_follow_step = counted
    return session, steps


def run_quietly(session: SimulatedSession) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        session.run()


def board_cost_figures(frames: int = 20000) -> None:
    """What the session's own calls cost it per frame: one frame() and one step()."""
    board = StatusBoard()
    image = np.zeros((480, 640, 3), np.uint8)
    pose = HeadPose(0.0, 0.0)
    started = time.perf_counter()
    for i in range(frames):
        board.frame(Frame(i / 30.0, image, i), "follow_face", pose)
        step = FollowStep(
            frame_index=i,
            t=i / 30.0,
            pose=pose,
            detections=(),
            track=None,
            goal=None,
            scanning=False,
        )
        board.step(step)
    us = (time.perf_counter() - started) / frames * 1e6
    print(f"board.frame + board.step per frame: {us:.1f} us ({us / 33333.3:.2%} of a 30 Hz frame)")


def window_figures(follow_s: float, window_s: float = 1.0) -> None:
    """One session feeding the board, a browser watching in every other window: the machine's
    other load changes slowly, so neighbouring windows compare what watching costs."""
    board = StatusBoard()
    session, steps = following_session(follow_s, board)
    runner = threading.Thread(target=run_quietly, args=(session,))
    windows: list[tuple[bool, float, float]] = []
    streamed = 0
    with Dashboard(board, port=0) as dash:
        runner.start()
        while len(steps) < 2:
            time.sleep(0.01)
        watched = False
        while runner.is_alive():
            started = time.perf_counter()
            if watched:
                with Browser(dash) as browser:
                    time.sleep(window_s)
                streamed += browser.frames
            else:
                time.sleep(window_s)
            windows.append((watched, started, time.perf_counter()))
            watched = not watched
        runner.join()
    frames = {True: 0, False: 0}
    seconds = {True: 0.0, False: 0.0}
    for watched, start, end in windows[:-1]:  # the last one saw the session end
        frames[watched] += sum(start <= t < end for t in steps)
        seconds[watched] += end - start
    unwatched, watched = (frames[w] / seconds[w] for w in (False, True))
    ratio = watched / unwatched
    print(
        f"one session, {len(windows) - 1} alternating {window_s:g} s windows: "
        f"{unwatched:.1f} fps unwatched, {watched:.1f} fps watched ({streamed} frames streamed)"
    )
    print(
        f"frame rate with / without a watching browser: {ratio:.3f}; cost {1 - ratio:.1%}; "
        f"cost / 10 % target: {(1 - ratio) / 0.10:.2f} (below 1 meets it)"
    )


def status_latency_figures(requests: int) -> None:
    board = StatusBoard()
    session, _ = following_session(requests / 12.0 + 2.0, board, paced=True)
    runner = threading.Thread(target=run_quietly, args=(session,))
    ms, states = [], set()
    with Dashboard(board, port=0) as dash, Browser(dash):
        runner.start()
        while board.snapshot().state != "follow_face":
            time.sleep(0.05)
        for _ in range(requests):
            started = time.perf_counter()
            with fetch(dash, "api/status") as reply:
                body = reply.read()
            ms.append((time.perf_counter() - started) * 1000.0)
            states.add(body.split(b'"state": "')[1].split(b'"')[0].decode())
            time.sleep(0.05)
        runner.join()
    ms.sort()
    p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))]
    print(
        f"\n/api/status while following (paced to 30 Hz, a browser streaming), {len(ms)} requests"
    )
    print(f"states seen: {', '.join(sorted(states))}")
    print(f"p50 {statistics.median(ms):.2f} ms  p95 {p95:.2f} ms  max {ms[-1]:.2f} ms")
    print(f"max / 50 ms target: {ms[-1] / 50:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--follow-s", type=float, default=30.0, help="simulated seconds")
    parser.add_argument("--requests", type=int, default=200)
    args = parser.parse_args()
    print("tracking loop, lockstep as fast as the CPU allows, following a walking person")
    board_cost_figures()
    window_figures(args.follow_s)
    status_latency_figures(args.requests)


if __name__ == "__main__":
    main()
