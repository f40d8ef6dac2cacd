"""When each command reaches the state machine: time-stamped, spaced out, or as typed.

A command file's time stamps are seconds of session time. Lines without one
follow the previous command after `gap_s`, as a person would speak them. Lines
typed on a terminal arrive when they are typed.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Iterable, Iterator

from speech.command_file import CommandFileProblem, TimedCommand

log = logging.getLogger(__name__)


class CommandSchedule:
    """Commands due at session times; `due(now)` hands out the ones whose time has come."""

    def __init__(self, commands: Iterable[TimedCommand], gap_s: float = 3.0, first_s: float = 1.0):
        self._pending: list[tuple[float, TimedCommand]] = []
        t = first_s - gap_s
        for command in commands:
            t = command.t if command.t is not None else t + gap_s
            self._pending.append((t, command))
        self._pending.sort(key=lambda item: item[0])
        self.last_t = self._pending[-1][0] if self._pending else 0.0

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        while self._pending and self._pending[0][0] <= now:
            yield self._pending.pop(0)

    @property
    def exhausted(self) -> bool:
        return not self._pending


class LiveCommands:
    """Commands that a producer thread hands over as they come; due at once, exhausted when
    the producer is done. Subclasses give `produce()`, which calls `put` for each."""

    def __init__(self, name: str):
        self._queue: queue.Queue[TimedCommand | None] = queue.Queue()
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
        while not self._done:
            try:
                command = self._queue.get_nowait()
            except queue.Empty:
                return
            if command is None:
                self._done = True
                return
            self.last_t = now
            yield now, command

    @property
    def exhausted(self) -> bool:
        return self._done


class TypedCommands(LiveCommands):
    """Lines typed on a terminal, due as soon as they are read; exhausted at end of input."""

    def __init__(self, items: Iterator[TimedCommand | CommandFileProblem]):
        super().__init__("typing")
        self._items = items
        self.start()

    def produce(self) -> None:
        for item in self._items:
            if isinstance(item, CommandFileProblem):
                log.warning("skipped %s", item)
            else:
                self.put(item)
