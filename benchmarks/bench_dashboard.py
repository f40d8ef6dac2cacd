"""Dashboard figures, measured in one run: what it costs the tracking loop's frame rate
(the same following session with and without a dashboard that a browser watches), and how
fast /api/status answers while Eva follows.

    python benchmarks/bench_dashboard.py [--follow-s 10] [--pairs 2] [--requests 200]

Targets (issue 7): the dashboard costs the loop < 10 % of its frame rate (ratio > 0.90);
/api/status answers within 50 ms while following.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import threading
import time
import urllib.request
from pathlib import Path

from app.config import load_config, set_value
from app.dashboard import Dashboard
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.status import StatusBoard
from speech.command_file import TimedCommand
from speech.commands import english

# Until the session takes a status board itself, the tests' feed does its wiring.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_dashboard import BoardFeed  # noqa: E402


class Browser:
    """What an open page costs the server: the MJPEG stream and the page's 0.4 s polling."""

    def __init__(self, base: str):
        self.base = base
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
        with urllib.request.urlopen(self.base + "stream.mjpg", timeout=10) as reply:
            while not self.stop.is_set():
                line = reply.readline()
                if not line:
                    return
                if line.lower().startswith(b"content-length:"):
                    reply.readline()
                    reply.read(int(line.split(b":")[1]))
                    self.frames += 1

    def _poll(self) -> None:
        while not self.stop.wait(0.4):
            with urllib.request.urlopen(self.base + "api/dashboard", timeout=10) as reply:
                reply.read()


def following_session(follow_s: float, board: StatusBoard | None, paced: bool = False):
    """A session that follows for `follow_s` simulated seconds; (session, follow-step times)."""
    config = load_config(None)
    set_value(config, "speaker.kind", "transcript")
    built = build(config, simulated=True)
    commands = [TimedCommand(1.0, "follow me", 0), TimedCommand(1.0 + follow_s, "goodbye", 0)]
    schedule = CommandSchedule(commands)
    session = SimulatedSession(built.robot, built.world, english(), schedule)
    steps: list[float] = []
    inner = built.robot.on_follow_step

    def counted(step) -> None:
        steps.append(time.perf_counter())
        inner(step)

    built.robot.on_follow_step = counted
    if board is not None:
        feed = BoardFeed(session, board, schedule, paced=paced)
        session.schedule = feed
        # The feed never runs out; the scripted goodbye ends the session.
    return session, steps


def follow_fps(steps: list[float]) -> float:
    return (len(steps) - 1) / (steps[-1] - steps[0])


def run_quietly(session: SimulatedSession) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        session.run()


def frame_rate_figures(follow_s: float, pairs: int) -> None:
    print(f"tracking loop, lockstep as fast as the CPU allows, {follow_s:g} s of following")
    print(f"{'run':>4} {'without fps':>12} {'with fps':>9} {'ratio':>6} {'streamed':>9}")
    ratios = []
    for run in range(pairs):
        session, steps = following_session(follow_s, None)
        run_quietly(session)
        without = follow_fps(steps)
        board = StatusBoard()
        session, steps = following_session(follow_s, board)
        with Dashboard(board, port=0) as dash, Browser(dash.url) as browser:
            run_quietly(session)
        with_ = follow_fps(steps)
        ratios.append(with_ / without)
        print(f"{run:>4} {without:>12.1f} {with_:>9.1f} {ratios[-1]:>6.3f} {browser.frames:>9}")
    ratio = statistics.mean(ratios)
    print(f"frame rate with / without dashboard: {ratio:.3f} (mean); cost {1 - ratio:.1%}")
    print(f"cost / 10 % target: {(1 - ratio) / 0.10:.2f}  (below 1 meets it)")


def status_latency_figures(requests: int) -> None:
    board = StatusBoard()
    session, _ = following_session(requests / 12.0 + 2.0, board, paced=True)
    runner = threading.Thread(target=run_quietly, args=(session,))
    ms, states = [], set()
    with Dashboard(board, port=0) as dash, Browser(dash.url):
        runner.start()
        while board.snapshot().state != "follow_face":
            time.sleep(0.05)
        for _ in range(requests):
            started = time.perf_counter()
            with urllib.request.urlopen(dash.url + "api/status", timeout=10) as reply:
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
    parser.add_argument("--follow-s", type=float, default=10.0)
    parser.add_argument("--pairs", type=int, default=2)
    parser.add_argument("--requests", type=int, default=200)
    args = parser.parse_args()
    frame_rate_figures(args.follow_s, args.pairs)
    status_latency_figures(args.requests)


if __name__ == "__main__":
    main()
