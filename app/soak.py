"""`eva bench soak`: the simulated world under an endless stream of commands, watched for
leaks (memory, threads) and errors, for a head that runs all day at a fair."""

from __future__ import annotations

import contextlib
import io
import itertools
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from app.config import Config, set_value
from app.devices import build, session_language
from app.session import SimulatedSession
from speech.command_file import TimedCommand

# Said once, first: a visitor is enrolled (enrolling on every round would grow the
# database, which is data, not a leak).
FIRST = ("look ahead", "learn person Visitor")
# One round of what visitors say; every command the chart knows appears.
ROUND = (
    "hello",
    "follow me",
    "how are you",
    "follow me",
    "stop",
    "who am i",
    "look left",
    "look right",
    "what is the weather like",
    "look down",
    "what is this",
    "look ahead",
    "sleep",
    "stop",
)
GAP_S = 2.5  # simulated seconds between commands
WARM_UP_FRACTION = 0.1  # memory "at start" is read after this share of the run


def rss_mb() -> float:
    """Resident memory of this process (Linux /proc), in MiB."""
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise OSError("VmRSS not found in /proc/self/status")


class SoakSchedule:
    """Commands every GAP_S simulated seconds until the wall-clock deadline, then goodbye."""

    def __init__(
        self,
        minutes: float,
        on_warm: Callable[[], None],
        progress: Callable[[int, int, str], None] | None = None,
    ):
        """`progress(seconds, of seconds, "n commands")` as the wall-clock time goes."""
        self._minutes = minutes
        self._progress = progress
        self._deadline: float | None = None  # set when the session asks first: after start
        self._warm_at: float | None = None
        self._on_warm = on_warm
        self._texts = itertools.chain(FIRST, itertools.cycle(ROUND))
        self._next_t = 1.0
        self._finished = False
        self.count = 0
        self.last_t = 0.0

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        if self._deadline is None:
            self._deadline = time.monotonic() + self._minutes * 60.0
            self._warm_at = time.monotonic() + self._minutes * 60.0 * WARM_UP_FRACTION
        if self._progress is not None:
            left = max(0.0, self._deadline - time.monotonic())
            total = round(self._minutes * 60.0)
            self._progress(total - round(left), total, f"{self.count} commands")
        if self._warm_at is not None and time.monotonic() >= self._warm_at:
            self._warm_at = None
            self._on_warm()
        while not self._finished and now >= self._next_t:
            text = next(self._texts)
            if time.monotonic() >= self._deadline:
                text, self._finished = "goodbye", True
            self.count += 1
            self.last_t = self._next_t
            yield self._next_t, TimedCommand(self._next_t, text, 0)
            self._next_t += GAP_S

    @property
    def exhausted(self) -> bool:
        return self._finished


def soak(
    config: Config,
    minutes: float,
    data: Path | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Run the soak; `data` is the data directory, by default a temporary one, so the
    visitors it enrolls never join the user's own people; `progress` hears the seconds."""
    if data is None:
        with tempfile.TemporaryDirectory(prefix="eva-soak-") as temporary:
            return soak(config, minutes, Path(temporary), progress)
    set_value(config, "speaker.kind", "transcript")
    start = {}

    def warm() -> None:
        start["rss"] = rss_mb()

    schedule = SoakSchedule(minutes, warm, progress)
    built = build(config, simulated=True, data=data)
    session = SimulatedSession(built.robot, built.world, session_language(config), schedule)
    start["threads"] = threading.active_count()  # idle, as at the end
    started = time.monotonic()
    with contextlib.redirect_stdout(io.StringIO()):
        chart = session.run()
    if "rss" not in start:
        warm()
    return {
        "minutes": round((time.monotonic() - started) / 60.0, 3),
        "sim_minutes": round(built.world.t / 60.0, 3),
        "rss_mb_start": round(start["rss"], 1),
        "rss_mb_end": round(rss_mb(), 1),
        "threads_start": start["threads"],
        "threads_end": threading.active_count(),
        "errors": len(chart.problems),
        "commands": schedule.count,
        "exit": "end" if chart.is_terminated else "running",
    }
