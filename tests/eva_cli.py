"""Runs the `eva` command in a child process, as a user would, for the end-to-end tests."""

import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_eva(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """`eva ARGS...` with this interpreter; output captured as text, no input (a command
    read from stdin ends at once). Five minutes allow a loaded machine's first run, which
    also trains the built-in object model."""
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def start_demo_dashboard(data: Path) -> subprocess.Popen:
    """`eva demo --dashboard` on a free port with its own data directory; stderr (text) is
    for test_dashboard.printed_url, which drains it."""
    return subprocess.Popen(
        [str(Path(sys.executable).with_name("eva")), "demo", "--dashboard", "--port", "0"]
        + ["--data-dir", str(data)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def peak_memory(command: list, stdin=subprocess.DEVNULL, timeout: float = 300):
    """(exit code, stdout, stderr, peak resident memory in MiB) of `command` run from the
    repository, read from the child's own rusage. Its output goes to files, so a chatty
    child never blocks on a pipe; one still running after `timeout` is killed (the test
    then fails on its exit code instead of hanging the run)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        child = subprocess.Popen(
            [str(c) for c in command], stdin=stdin, stdout=out, stderr=err, cwd=REPO
        )
        timer = threading.Timer(timeout, child.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(child.pid, 0)
        finally:
            timer.cancel()
        child.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        return child.returncode, out.read(), err.read(), usage.ru_maxrss / 1024


def strict_json(text: str):
    """JSON as the standard has it: NaN and Infinity, which Python's json reads, refused."""

    def refuse(constant: str):
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


def threads_since(before: set[threading.Thread]) -> list[str]:
    """Names of the threads alive now that were not in `before`: what a test left running.
    A count would also drop when an earlier test's thread ends meanwhile."""
    return [t.name for t in threading.enumerate() if t not in before]
