"""Runs the `eva` command in a child process, as a user would, for the end-to-end tests."""

import subprocess
import sys
from pathlib import Path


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
