"""When each command reaches the state machine: time-stamped, spaced out, or as read.

A command file's time stamps are seconds of session time. Lines without one
follow the previous command after `gap_s`, as a person would speak them, and never
after the next time-stamped line: the file's order is kept. Lines
from stdin (typed on a terminal, or a pipe) arrive when they are read.

A schedule whose next command is WAIT_NOTICE_S or more ahead says so, once, through
its `tell`: a session waiting for it would otherwise look hung.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable, Iterable, Iterator

from speech.command_file import CommandFileProblem, TimedCommand

log = logging.getLogger(__name__)

WAIT_NOTICE_S = 30.0
# Commands read from stdin and not yet due; the reader waits while this many do.
MAX_QUEUED = 64

Tell = Callable[[str], None]


class WaitNotice:
    """Says "next command at 00:12:30 (line 3), waiting" once per command that far ahead."""

    def __init__(self, tell: Tell | None):
        self._tell = tell
        self._told: TimedCommand | None = None

    def check(self, t: float, command: TimedCommand, now: float) -> None:
        if self._tell is None or t - now < WAIT_NOTICE_S or command is self._told:
            return
        self._told = command
        minutes, seconds = divmod(round(t), 60)
        hours, minutes = divmod(minutes, 60)
        self._tell(
            f"next command at {hours:02d}:{minutes:02d}:{seconds:02d} "
            f"(line {command.line}), waiting"
        )


class CommandSchedule:
    """Commands due at session times; `due(now)` hands out the ones whose time has come."""

    def __init__(
        self,
        commands: Iterable[TimedCommand],
        gap_s: float = 3.0,
        first_s: float = 1.0,
        tell: Tell | None = None,
    ):
        """`tell` hears when the next command is far ahead (None: nobody is told)."""
        commands = list(commands)
        # The next time stamp after each line: a line without one is due `gap_s` after the
        # one before it, but never after the next time-stamped line (it came before it in
        # the file: "1 hello / look left / 2 goodbye" must not end before "look left").
        following: list[float] = []
        upcoming = float("inf")
        for command in reversed(commands):
            following.append(upcoming)
            if command.t is not None:
                upcoming = command.t
        following.reverse()
        self._pending: list[tuple[float, TimedCommand]] = []
        t = first_s - gap_s
        for command, cap in zip(commands, following, strict=True):
            t = command.t if command.t is not None else min(t + gap_s, cap)
            self._pending.append((t, command))
        self._pending.sort(key=lambda item: item[0])  # stable: lines of one time keep order
        self.last_t = self._pending[-1][0] if self._pending else 0.0
        self._notice = WaitNotice(tell)

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        while self._pending and self._pending[0][0] <= now:
            yield self._pending.pop(0)
        if self._pending:
            self._notice.check(*self._pending[0], now)

    @property
    def exhausted(self) -> bool:
        return not self._pending


class LiveCommands:
    """Commands that a producer thread hands over as they come; due at once, exhausted when
    the producer is done. Subclasses give `produce()`, which calls `put` for each; with a
    `maxsize`, `put` waits while that many are queued."""

    def __init__(self, name: str, maxsize: int = 0):
        self._queue: queue.Queue[TimedCommand | None] = queue.Queue(maxsize)
        self._done = False
        self.last_t = 0.0
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def produce(self) -> None:
        raise NotImplementedError

    def put(self, command: TimedCommand) -> None:
        self._queue.put(command)

    def _run(self) -> None:
        try:
            self.produce()
        except Exception as err:  # a device or engine that fails ends the input, not Eva
            log.error("%s stopped: %s", self._thread.name, err)
        finally:
            self._queue.put(None)

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        while (command := self._next()) is not None:
            self.last_t = now
            yield now, command

    def _next(self) -> TimedCommand | None:
        """The next command handed over, or None if there is none yet (or no more)."""
        if self._done:
            return None
        try:
            command = self._queue.get_nowait()
        except queue.Empty:
            return None
        self._done = command is None
        return command

    @property
    def exhausted(self) -> bool:
        return self._done


class TypedCommands(LiveCommands):
    """Lines from stdin, a terminal or a pipe, as they are read; exhausted at end of input.

    An untimed line is due when it is read; a time-stamped one at its time of the session,
    or at once if that has passed. Lines keep their order: one read after a time stamp still
    to come waits for it. A session's loop takes one command a round (a frame). At most
    MAX_QUEUED commands wait; meanwhile the reader stops reading, so a flood
    (`yes "follow me" | eva run ...`) waits in the pipe, its producer held back, instead
    of growing in memory. Skipped lines are told with their number. A simulated session
    fed this way keeps to the wall clock (app/runner.py), so "when read" is a session time.
    """

    def __init__(self, items: Iterator[TimedCommand | CommandFileProblem], tell: Tell):
        super().__init__("typing", MAX_QUEUED)
        self._items = items
        self._tell = tell
        self._held: TimedCommand | None = None  # the next command, its time not yet come
        self._notice = WaitNotice(tell)
        self.start()

    def produce(self) -> None:
        for item in self._items:
            if isinstance(item, CommandFileProblem):
                self._tell(f"skipped {item}")
            else:
                self.put(item)

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        """One command at most: the reader refills the queue as fast as it is emptied, so
        more would let a flood hold the session's loop (and its clock) for ever."""
        if self._held is None:
            self._held = self._next()
        command = self._held
        if command is None:
            return
        if command.t is not None and command.t > now:
            self._notice.check(command.t, command, now)
            return
        self._held = None
        self.last_t = now
        yield now, command

    @property
    def exhausted(self) -> bool:
        return self._done and self._held is None
