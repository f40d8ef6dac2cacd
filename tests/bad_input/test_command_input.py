"""Commands that would make a session hang or grow without end: a time stamp far beyond any
session, a pipe read to its end before anything runs, a flood of lines; and the session
report's figures that no frame defined, written as JSON's null.

The subprocesses' timeouts are guards against the old hangs, not timing asserts."""

import json
import queue
import signal
import subprocess
import sys
import threading
import time

import pytest
from eva_cli import peak_memory, run_eva, strict_json

from app.commands.session import LONGEST_SESSION_S
from app.report import FollowMeter
from app.schedule import CommandSchedule, TypedCommands
from speech.command_file import MAX_SESSION_S, TimedCommand, iter_commands, read_commands

GUARD_S = 300  # a first run in a test run also trains the built-in object model


@pytest.fixture
def transcript(tmp_path):
    config = tmp_path / "transcript.toml"
    config.write_text('[speaker]\nkind = "transcript"\n')
    return str(config)


def eva(*args: str) -> list[str]:
    return [sys.executable, "-m", "app.cli", *args]


def test_a_time_stamp_beyond_any_session_is_skipped_by_line_and_the_session_ends(
    tmp_path, transcript
):
    commands = tmp_path / "commands.txt"
    commands.write_text("0.5 hello\n999999999 goodbye\n")
    result = run_eva("run", "--sim", "--commands", commands, "--config", transcript)
    assert result.returncode == 0, result.stderr
    assert (
        f"eva: skipped {commands}:2: time stamp 999999999 s is beyond the longest session "
        "(86400 s)" in result.stderr
    )
    assert "Eva: Hello, I am Eva." in result.stdout and "Eva: Goodbye!" in result.stdout
    assert "Traceback" not in result.stderr


def test_a_time_stamp_beyond_max_s_is_skipped(tmp_path, transcript):
    commands = tmp_path / "commands.txt"
    commands.write_text("0.5 hello\n50 look left\n")
    report = tmp_path / "report.json"
    result = run_eva(
        "run", "--sim", "--commands", commands, "--max-s", "5", "--config", transcript,
        "--report", report,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert f"{commands}:2: time stamp 50 s is beyond the longest session (5 s)" in result.stderr
    written = strict_json(report.read_text())
    assert [c["text"] for c in written["commands"]] == ["hello", "goodbye"]
    assert written["sim_s"] < 5.0  # the commands ran out: it did not wait for line 2
    # No frame followed anyone: the figures are undefined, not 0.
    assert written["follow"]["frames"] == 0
    assert written["follow"]["centred_fraction"] is None
    assert written["follow"]["mean_error_px"] is None


@pytest.mark.parametrize(
    "max_s, why",
    [
        ("nan", "nan is not a number from 0.1 to 86400"),
        ("0", "0 is not a number from 0.1 to 86400"),
        ("90000", "90000 is not a number from 0.1 to 86400"),
        ("soon", "'soon' is not a number"),
    ],
)
def test_max_s_is_a_number_of_seconds_up_to_the_longest_session(max_s, why):
    result = run_eva("run", "--sim", "--max-s", max_s, timeout=60)
    assert result.returncode == 2
    assert f"argument --max-s: {why}" in result.stderr


def test_the_parser_knows_the_longest_session():
    assert LONGEST_SESSION_S == MAX_SESSION_S


def test_a_session_waiting_long_for_its_next_command_says_so(tmp_path, transcript):
    commands = tmp_path / "commands.txt"
    commands.write_text("# a long pause\n45 goodbye\n")
    result = run_eva("run", "--sim", "--commands", commands, "--config", transcript)
    assert result.returncode == 0, result.stderr
    assert "eva: next command at 00:00:45 (line 2), waiting" in result.stderr
    assert result.stderr.count("waiting") == 1
    assert "Eva: Goodbye!" in result.stdout


def test_schedules_tell_of_a_far_command_once():
    told = []
    schedule = CommandSchedule([TimedCommand(3725.0, "goodbye", 4)], tell=told.append)
    assert list(schedule.due(0.0)) == [] and list(schedule.due(10.0)) == []
    assert told == ["next command at 01:02:05 (line 4), waiting"]
    near = CommandSchedule([TimedCommand(20.0, "goodbye", 1)], tell=told.append)
    assert list(near.due(0.0)) == [] and len(told) == 1


def test_a_line_without_a_time_is_never_due_after_the_next_timed_one():
    """It was due 3 s after the line before it, whatever came next: "look left" ran after
    "6 look right", and in "1 hello / look left / 2 goodbye" never ran at all."""
    commands, problems = read_commands(["5 hello", "look left", "6 look right", "look up"])
    assert problems == []
    schedule = CommandSchedule(commands)
    due = [(t, c.text) for t, c in schedule.due(100.0)]
    assert due == [(5.0, "hello"), (6.0, "look left"), (6.0, "look right"), (9.0, "look up")]
    commands, _ = read_commands(["1 hello", "look left", "2 goodbye"])
    texts = [c.text for _, c in CommandSchedule(commands).due(100.0)]
    assert texts == ["hello", "look left", "goodbye"]


def test_stdin_lines_run_in_order_timed_ones_at_their_time_or_at_once():
    told = []
    lines = ["hello", "5 look left", "stop", "3 sleep", "100 goodbye"]
    typed = TypedCommands(iter_commands(lines, "<stdin>"), told.append)
    typed._thread.join(timeout=60)  # the reader has read every line
    texts = lambda now: [command.text for _, command in typed.due(now)]  # noqa: E731
    assert texts(0.0) == ["hello"]
    assert texts(0.0) == [] and texts(4.9) == []  # look left waits for 5 s, stop behind it
    assert texts(5.0) == ["look left"] and texts(5.0) == ["stop"] and texts(5.0) == []
    assert not typed.exhausted
    assert texts(6.0) == [] and texts(7.0) == []
    assert told == [
        "skipped <stdin>:4: time stamp 3 s is before 5 s at line 2",
        "next command at 00:01:40 (line 5), waiting",
    ]
    assert texts(250.0) == ["goodbye"]  # past its time: at once
    assert texts(250.0) == [] and typed.exhausted and typed.last_t == 250.0


def _piped(command: list[str], errors) -> subprocess.Popen:
    """`command` with a pipe to its stdin, its stdout read as text, its stderr to `errors`
    (a file: a pipe nobody reads could fill and stall the child)."""
    with errors.open("w") as stderr:
        return subprocess.Popen(
            command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            preexec_fn=_sigint_taken,
        )


def _sigint_taken() -> None:
    """In the child: SIGINT as a terminal's Ctrl-C, even where the test run was started
    with it ignored (a job a script put in the background), which Eva would honour."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _lines_of(stream, into: queue.Queue) -> threading.Thread:
    def read() -> None:
        for line in stream:
            into.put(line)
        into.put(None)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


def _wait_for(lines: queue.Queue, wanted: str, seen: list[str]) -> None:
    """Reads lines until `wanted` appears; the guard fails a session that never says it."""
    while True:
        try:
            line = lines.get(timeout=GUARD_S)
        except queue.Empty:
            pytest.fail(f"no {wanted!r} within {GUARD_S} s; output so far: {seen}")
        if line is None:
            pytest.fail(f"output ended without {wanted!r}: {seen}")
        seen.append(line)
        if wanted in line:
            return


def test_piped_commands_run_as_they_arrive_not_when_the_pipe_closes(tmp_path, transcript):
    errors = tmp_path / "stderr.txt"
    eva_run = _piped(eva("run", "--sim", "--commands", "-", "--config", transcript), errors)
    try:
        lines: queue.Queue = queue.Queue()
        reader = _lines_of(eva_run.stdout, lines)
        seen: list[str] = []
        eva_run.stdin.write("hello\n12:xx follow me\n")
        eva_run.stdin.flush()
        _wait_for(lines, "Eva: Hello, I am Eva.", seen)  # answered, the pipe still open
        eva_run.stdin.write("what is the weather like\n")
        eva_run.stdin.flush()
        _wait_for(lines, "Eva:", seen)
        eva_run.stdin.write("goodbye\n")
        eva_run.stdin.close()
        _wait_for(lines, "Eva: Goodbye!", seen)
        assert eva_run.wait(timeout=GUARD_S) == 0, errors.read_text()
        reader.join(timeout=GUARD_S)
    finally:
        eva_run.kill()
        eva_run.wait()
    said = errors.read_text()
    assert "eva: skipped <stdin>:2: malformed time stamp '12:xx'" in said
    assert "Traceback" not in said and "Fatal Python error" not in said


def test_a_flood_of_piped_lines_is_held_back_in_the_pipe_and_max_s_ends_it(transcript):
    run = eva("run", "--sim", "--commands", "-", "--max-s", "3", "--config", transcript)
    code, _, _, baseline_mb = peak_memory(run, timeout=GUARD_S)  # no commands, same session
    assert code == 0
    producer = subprocess.Popen(
        'yes "follow me" | head -n 2000000', shell=True, stdout=subprocess.PIPE
    )
    try:
        code, _, _, flood_mb = peak_memory(run, producer.stdout, GUARD_S)
        producer.stdout.close()  # its writers now get a broken pipe and end
    finally:
        producer.wait(timeout=GUARD_S)
    assert code == 0
    # Two million commands held would be several hundred MiB (they were, at ~300 bytes each).
    assert flood_mb < baseline_mb + 100, (baseline_mb, flood_mb)


def test_a_follow_meter_that_saw_no_face_in_reach_gives_null_not_zero():
    meter = FollowMeter(640, 480)
    assert meter.summary()["centred_fraction"] is None
    meter.add(0.0, None, False, False)  # following, nobody there
    meter.add(0.1, (320.0, 240.0), False, False)  # a face, but out of the head's reach
    summary = meter.summary()
    assert summary["frames"] == 2
    assert summary["centred_fraction"] is None and summary["mean_error_px"] is None
    assert strict_json(json.dumps(summary, allow_nan=False))["centred_fraction"] is None
    meter.add(0.2, (320.0, 240.0), True, True)
    assert meter.summary()["centred_fraction"] == 1.0
    assert meter.summary()["mean_error_px"] == 0.0


def test_a_pipeline_run_that_tracked_no_frame_has_null_latency_and_strict_json():
    """`eva bench pipeline --seconds 0.03` tracks no frame: its latency was NaN, which the
    strict dump refused with exit 2; it is null, and one tracked frame gives a number."""
    from app.capture import PipelineMeter
    from hardware.protocols import Frame

    meter = PipelineMeter()
    meter.frame_in(Frame(t=0.0, image=None, index=0))
    figures = meter.stats().as_dict()
    assert figures["latency_ms_p50"] is None and figures["latency_ms_p95"] is None
    assert strict_json(json.dumps(figures, allow_nan=False))["frames_in"] == 1
    meter.tracked(0)
    assert meter.stats().latency_ms_p95 >= 0.0


@pytest.mark.parametrize(
    ("where", "says"),
    [("missing/r.json", "there is no folder"), (".", "is a folder; name the file to write")],
)
def test_a_report_path_that_cannot_be_written_is_refused_before_the_session(tmp_path, where, says):
    """It was found only when the report was written, after the whole session."""
    done = run_eva("run", "--sim", "--max-s", "600", "--report", tmp_path / where)
    assert done.returncode == 2, done.stderr
    assert says in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize("live", [False, True], ids=["sim", "live"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["term", "int"])
def test_a_session_stopped_by_a_signal_ends_as_goodbye_with_its_report_and_recording(
    tmp_path, signum, live
):
    """SIGTERM killed the simulated session at once, without a word; Ctrl-C left it with no
    report and a recording without its end. Live: a camera reading an image folder."""
    import cv2
    import numpy as np

    from app.recording import read_recording

    config = tmp_path / "eva.toml"
    config.write_text('[speaker]\nkind = "transcript"\n[objects]\ndepth = "none"\n')
    where = ["--sim"]
    if live:
        folder = tmp_path / "frames"
        folder.mkdir()
        for i in range(600):  # 20 s at 30 Hz: the signal comes first
            cv2.imwrite(str(folder / f"{i:04d}.png"), np.full((120, 160, 3), i % 255, np.uint8))
        config.write_text(config.read_text() + f'[camera]\nsource = "{folder}"\n')
        where = []
    report, record = tmp_path / "report.json", tmp_path / "rec"
    run = eva("run", *where, "--config", str(config), "--commands", "-", "--max-s", "300")
    errors = tmp_path / "stderr.txt"
    child = _piped(run + ["--report", str(report), "--record", str(record)], errors)
    try:
        lines: queue.Queue = queue.Queue()
        seen: list[str] = []
        _lines_of(child.stdout, lines)
        child.stdin.write("follow me\n")
        child.stdin.flush()
        _wait_for(lines, "Eva: OK, I will follow you.", seen)
        child.send_signal(signum)
        child.wait(timeout=GUARD_S)
    finally:
        child.kill()
        child.wait()
    err = errors.read_text()
    assert child.returncode == 0, err
    assert "Traceback" not in err
    written = strict_json(report.read_text())
    assert written["exit"] == "end" and written["transcript"][-1] == "Goodbye!"
    assert read_recording(record).end_t > 0  # whole: it has its end


def test_ctrl_c_while_the_demo_trains_its_object_model_stops_it_at_once(tmp_path):
    """The first Ctrl-C of a session asks it to stop between frames; while the start waits
    for the model a first run trains (13 s here) there was none, so nothing happened until
    the training ended. Now the start fails at once, says so, and leaves the video of the
    last run in place (it put a frameless file there)."""
    video = tmp_path / "demo.mp4"
    video.write_bytes(b"the last run's video")
    errors = tmp_path / "stderr.txt"
    run = eva("demo", "--typed", "--data-dir", str(tmp_path / "data"), "--video", str(video))
    child = _piped(run, errors)
    try:
        while "preparing the object model" not in errors.read_text(errors="replace"):
            assert child.poll() is None, errors.read_text()
            time.sleep(0.05)
        child.send_signal(signal.SIGINT)
        child.communicate(timeout=GUARD_S)
    finally:
        child.kill()
        child.wait()
    err = errors.read_text(errors="replace")
    assert child.returncode == 2 and "Traceback" not in err
    assert "eva: object model: stopped before it was ready" in err
    assert "demo: face centred" not in err  # no figures of a session that never began
    assert video.read_bytes() == b"the last run's video"
    assert "done]" not in err  # the bar was left as it stood, the training not waited for
