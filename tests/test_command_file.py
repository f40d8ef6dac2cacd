"""The text command source: time stamps, comments, garbage lines and file errors."""

import io
import sys

import pytest

from speech import (
    CommandFileProblem,
    TimedCommand,
    iter_commands,
    open_commands,
    read_commands,
)
from speech.command_file import MAX_LINE, bounded_lines, stdin_lines


def test_plain_lines_comments_and_blanks():
    commands, problems = read_commands(
        ["# a script\n", "\n", "hello\n", "   \n", "  follow me  \r\n", "stop # enough now\n"]
    )
    assert commands == [
        TimedCommand(None, "hello", 3),
        TimedCommand(None, "follow me", 5),
        TimedCommand(None, "stop", 6),
    ]
    assert problems == []


@pytest.mark.parametrize(
    ("line", "t", "text"),
    [
        ("12.5 follow me", 12.5, "follow me"),
        ("3 stop", 3.0, "stop"),
        ("00:12.5 follow me", 12.5, "follow me"),
        ("2:03 look left", 123.0, "look left"),
        ("1:00:02.5 sleep", 3602.5, "sleep"),
        ("[12.5] follow me", 12.5, "follow me"),
        ("[ 00:12.5 ]follow me", 12.5, "follow me"),
        ("12.5\tfollow   me", 12.5, "follow   me"),
    ],
)
def test_time_stamp_formats(line, t, text):
    commands, problems = read_commands([line])
    assert problems == []
    assert commands == [TimedCommand(t, text, 1)]


def test_equal_time_stamps_and_untimed_lines_may_follow_timed_ones():
    commands, problems = read_commands(["1 hello", "1 follow me", "stop", "2 sleep"])
    assert [c.t for c in commands] == [1.0, 1.0, None, 2.0]
    assert problems == []


def test_readable_text_that_is_no_command_is_kept():
    commands, problems = read_commands(["banana split", "5 what is the weather"])
    assert commands == [
        TimedCommand(None, "banana split", 1),
        TimedCommand(5.0, "what is the weather", 2),
    ]
    assert problems == []


@pytest.mark.parametrize(
    ("line", "what"),
    [
        ("12:xx follow", "malformed time stamp '12:xx'"),
        ("12.5.3 follow", "malformed time stamp '12.5.3'"),
        ("1:75 follow", "below 60"),
        ("1:61:00 follow", "below 60"),
        ("[12.5 follow", "never closed"),
        ("[soon] follow", "malformed time stamp 'soon'"),
        ("-3 follow", "negative time stamp '-3'"),
        ("12.5", "time stamp without a command"),
        ("[4]  # just a time", "time stamp without a command"),
        ("follow\x00me", "control character U+0000"),
        ("look \x1b[31mleft", "control character U+001B"),
        ("caf\ufffd follow", "undecodable bytes"),
        ("\udfff follow me", "lone surrogate U+DFFF"),  # JSON allows it; putText crashed
        ("x" * 201, "longer than 200 characters"),
        ("86400.5 goodbye", "time stamp 86400.5 s is beyond the longest session (86400 s)"),
        ("999999999 goodbye", "time stamp 999999999 s is beyond the longest session"),
        ("25:00:00 goodbye", "time stamp 90000 s is beyond the longest session"),
    ],
)
def test_garbage_lines_are_skipped_and_reported(line, what):
    commands, problems = read_commands(["hello", line, "stop"], source="script.txt")
    assert [c.text for c in commands] == ["hello", "stop"]
    assert len(problems) == 1
    assert problems[0].line == 2
    assert problems[0].message.startswith("script.txt:2: ")
    assert what in problems[0].message
    assert str(problems[0]) == problems[0].message


def test_a_line_of_exactly_200_characters_is_fine():
    commands, problems = read_commands(["x" * 200])
    assert problems == [] and len(commands) == 1


def test_decreasing_time_stamps_are_reported_against_the_previous_one():
    commands, problems = read_commands(["5 hello", "3 follow me", "4 stop", "6 sleep"], "s")
    assert [(c.t, c.text) for c in commands] == [(5.0, "hello"), (6.0, "sleep")]
    assert problems == [
        CommandFileProblem(2, "s:2: time stamp 3 s is before 5 s at line 1"),
        CommandFileProblem(3, "s:3: time stamp 4 s is before 5 s at line 1"),
    ]


def test_iter_commands_yields_in_line_order():
    items = list(iter_commands(["hello", "1:xx bad", "stop"]))
    assert [type(item).__name__ for item in items] == [
        "TimedCommand",
        "CommandFileProblem",
        "TimedCommand",
    ]


def test_open_commands_reads_a_file_and_reports_bad_bytes(tmp_path):
    path = tmp_path / "script.txt"
    path.write_bytes(
        b"\xef\xbb\xbf# BOM first\n1 hello\n2 caf\xe9 follow\n3 look l\xc3\xa9ft\r\n4 stop\n"
    )
    commands, problems = open_commands(path)
    assert commands == [
        TimedCommand(1.0, "hello", 2),
        TimedCommand(3.0, "look léft", 4),
        TimedCommand(4.0, "stop", 5),
    ]
    assert len(problems) == 1
    assert problems[0].line == 3
    assert problems[0].message.startswith(f"{path}:3: undecodable bytes")


def test_stdin_lines_decode_as_a_file_does(monkeypatch, tmp_path):
    piped = tmp_path / "piped"
    piped.write_bytes(b"\xef\xbb\xbf1 hello\n2 \xff\n")
    with piped.open(encoding="ascii") as stdin:  # its own decoding is not the one used
        monkeypatch.setattr(sys, "stdin", stdin)
        commands, problems = read_commands(stdin_lines(), "<stdin>")
    assert commands == [TimedCommand(1.0, "hello", 1)]
    assert [p.message for p in problems] == [
        "<stdin>:2: undecodable bytes (the file is not UTF-8 text)"
    ]


def test_stdin_lines_read_a_text_stdin(monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO("stop\n"))
    assert read_commands(stdin_lines()).commands == [TimedCommand(None, "stop", 1)]


def test_a_line_without_end_is_one_problem_and_is_not_held_whole():
    endless = io.StringIO("hello\n" + "x" * 1_000_000 + "\nstop\n")
    lines = list(bounded_lines(endless))
    assert max(map(len, lines)) <= MAX_LINE + 2
    commands, problems = read_commands(lines, "s")
    assert [(c.text, c.line) for c in commands] == [("hello", 1), ("stop", 3)]
    assert [p.message for p in problems] == ["s:2: line is longer than 200 characters"]


def test_the_session_end_bounds_time_stamps_when_given(tmp_path):
    path = tmp_path / "script.txt"
    path.write_text("1 hello\n120 goodbye\n")
    commands, problems = open_commands(path, longest_s=60.0)
    assert [c.text for c in commands] == ["hello"]
    assert [p.message for p in problems] == [
        f"{path}:2: time stamp 120 s is beyond the longest session (60 s)"
    ]


def test_open_commands_missing_path_or_directory(tmp_path):
    missing = tmp_path / "nope.txt"
    with pytest.raises(FileNotFoundError, match="nope.txt' does not exist"):
        open_commands(missing)
    with pytest.raises(IsADirectoryError, match="is a directory"):
        open_commands(str(tmp_path))
