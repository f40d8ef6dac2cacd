"""Runs the `eva` command in a child process, as a user would, for the end-to-end tests."""

import subprocess
import sys


def run_eva(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """`eva ARGS...` with this interpreter; output captured as text. Five minutes allow a
    loaded machine's first run, which also trains the built-in object model."""
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
