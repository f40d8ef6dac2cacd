"""Typed commands from a file or stdin: one per line, optionally time-stamped, garbage reported.

Format: `[time] text`, where time is seconds (`12.5`), minutes:seconds (`00:12.5`),
hours:minutes:seconds (`1:00:12.5`) or any of these in brackets (`[12.5]`). `#` starts a
comment; blank lines are skipped. A time stamp earlier than the one before is an error, as
is one beyond the longest session (a day, or the session's own end when it has one): a
session would otherwise wait silently for a command that never comes.

Problems are returned, not logged: every unusable line becomes one `CommandFileProblem`
whose message names the source, the line number and what was wrong. A line that is
readable but no command is kept; understanding it is the command language's job.
"""

from __future__ import annotations

import os
import re
import sys
import unicodedata
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, TextIO

MAX_LINE = 200
# The longest session a command file may plan for: a day of simulated or wall-clock time.
MAX_SESSION_S = 24 * 3600.0

# A line's first word is a time stamp if it starts like a number, so "12:xx follow" is an
# error instead of the command "12:xx follow".
_LOOKS_TIMED = re.compile(r"[+-]?\.?\d")
_TIME = re.compile(r"(?:(?:(?P<h>\d+):)?(?P<m>\d+):)?(?P<s>\d+(?:\.\d+)?)")
_BRACKETED = re.compile(r"\[(?P<stamp>[^\]]*)\](?P<rest>.*)")


@dataclass(frozen=True)
class TimedCommand:
    """One command line: its time stamp in seconds (None if it had none), text and line number."""

    t: float | None
    text: str
    line: int


@dataclass(frozen=True)
class CommandFileProblem:
    """A line that was skipped, and why: `message` is "source:line: what was wrong"."""

    line: int
    message: str

    def __str__(self) -> str:
        return self.message


class Commands(NamedTuple):
    """The commands read, and the problems with the lines that were skipped."""

    commands: list[TimedCommand]
    problems: list[CommandFileProblem]


class _BadLine(ValueError):
    """What is wrong with one line."""


def iter_commands(
    lines: Iterable[str], source: str = "<commands>", longest_s: float = MAX_SESSION_S
) -> Iterator[TimedCommand | CommandFileProblem]:
    """Commands and problems in line order, as lines arrive (so stdin can be typed live);
    a time stamp beyond `longest_s` seconds is a problem."""
    last: tuple[float, int] | None = None  # time and line of the last time stamp
    for number, raw in enumerate(lines, start=1):
        try:
            command = _parse_line(raw.rstrip("\r\n"), number)
            if command is None:
                continue
            if command.t is not None:
                if command.t > longest_s:
                    raise _BadLine(
                        f"time stamp {_s(command.t)} s is beyond the longest session "
                        f"({_s(longest_s)} s)"
                    )
                if last is not None and command.t < last[0]:
                    raise _BadLine(
                        f"time stamp {_s(command.t)} s is before {_s(last[0])} s at line {last[1]}"
                    )
                last = (command.t, number)
        except _BadLine as bad:
            yield CommandFileProblem(number, f"{source}:{number}: {bad}")
        else:
            yield command


def read_commands(
    lines: Iterable[str], source: str = "<commands>", longest_s: float = MAX_SESSION_S
) -> Commands:
    """All commands of `lines`, plus a problem for each line that had to be skipped."""
    commands, problems = [], []
    for item in iter_commands(lines, source, longest_s):
        (problems if isinstance(item, CommandFileProblem) else commands).append(item)
    return Commands(commands, problems)


def open_commands(path: str | os.PathLike[str], longest_s: float = MAX_SESSION_S) -> Commands:
    """Read a command file; undecodable bytes become reported problems. (Stdin is read as
    it arrives instead: `stdin_lines`.)"""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"command file {str(path)!r} is a directory, not a file")
    try:
        # utf-8-sig drops the byte-order mark some editors write; "replace" turns bad bytes
        # into U+FFFD, which the line check reports with its line number.
        with path.open(encoding="utf-8-sig", errors="replace") as file:
            return read_commands(bounded_lines(file), str(path), longest_s)
    except FileNotFoundError:
        raise FileNotFoundError(f"command file {str(path)!r} does not exist") from None


def stdin_lines() -> Iterator[str]:
    """Stdin's lines as they arrive, decoded as a command file is (bad bytes reported).

    Read through a reader of its own on file descriptor 0, not `sys.stdin`: a thread still
    waiting in it when the session ends must not hold the lock of the `sys.stdin` that the
    interpreter closes on its way out."""
    try:
        descriptor = sys.stdin.fileno()
    except (AttributeError, OSError, ValueError):  # stdin replaced by a text stream (tests)
        return bounded_lines(sys.stdin)
    return bounded_lines(open(descriptor, encoding="utf-8-sig", errors="replace", closefd=False))


def bounded_lines(stream: TextIO) -> Iterator[str]:
    """The stream's lines, none held longer than a command line may be: the rest of a longer
    one is read and dropped, so a line without end (a gigabyte with no newline) is one
    reported line, not a gigabyte in memory."""
    chunk = MAX_LINE + 2  # room for the longest line and its "\r\n"
    while line := stream.readline(chunk):
        if len(line) == chunk and not line.endswith("\n"):
            while (rest := stream.readline(chunk)) and not rest.endswith("\n"):
                pass
        yield line


def _parse_line(line: str, number: int) -> TimedCommand | None:
    """The line's command, None for a blank or comment line; raises _BadLine for garbage."""
    if len(line) > MAX_LINE:
        raise _BadLine(f"line is longer than {MAX_LINE} characters")
    text = line.split("#", 1)[0].strip()
    if not text:
        return None
    if "\ufffd" in text:
        raise _BadLine("undecodable bytes (the file is not UTF-8 text)")
    control = next((ch for ch in text if unicodedata.category(ch) == "Cc" and ch != "\t"), None)
    if control is not None:
        raise _BadLine(f"control character U+{ord(control):04X}")
    # A lone surrogate (JSON's "\udfff" on the dashboard or ROS) is no character, and
    # OpenCV's putText, drawing the heard text, crashed the process on it.
    surrogate = next((ch for ch in text if unicodedata.category(ch) == "Cs"), None)
    if surrogate is not None:
        raise _BadLine(f"lone surrogate U+{ord(surrogate):04X} (not a character)")
    t, text = _split_time(text)
    if not text:
        raise _BadLine("time stamp without a command")
    return TimedCommand(t, text, number)


def _split_time(text: str) -> tuple[float | None, str]:
    if text.startswith("["):
        bracketed = _BRACKETED.fullmatch(text)
        if bracketed is None:
            raise _BadLine("'[' of a time stamp is never closed")
        return _seconds(bracketed["stamp"].strip()), bracketed["rest"].strip()
    stamp, *rest = text.split(maxsplit=1)
    if not _LOOKS_TIMED.match(stamp):
        return None, text
    return _seconds(stamp), "".join(rest)


def _s(seconds: float) -> str:
    """Seconds as written in a command file: 999999999, not 1e+09; 12.5, not 12.500."""
    return f"{seconds:.3f}".rstrip("0").rstrip(".")


def _seconds(stamp: str) -> float:
    if stamp.startswith("-") and _LOOKS_TIMED.match(stamp):
        raise _BadLine(f"negative time stamp {stamp!r}")
    parts = _TIME.fullmatch(stamp)
    if parts is None:
        raise _BadLine(f"malformed time stamp {stamp!r} (use 12.5, 00:12.5 or [12.5])")
    hours, minutes = int(parts["h"] or 0), int(parts["m"] or 0)
    seconds = float(parts["s"])
    if (parts["m"] and seconds >= 60) or (parts["h"] and minutes >= 60):
        raise _BadLine(f"malformed time stamp {stamp!r} (minutes and seconds must be below 60)")
    return hours * 3600 + minutes * 60 + seconds
