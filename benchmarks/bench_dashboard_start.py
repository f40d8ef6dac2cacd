"""How soon `eva demo --dashboard` shows its camera and chart on an empty data directory.

    python benchmarks/bench_dashboard_start.py [--runs 5]

Each run starts the real command on a fresh empty data directory (so the built-in object
model has to be trained) and polls the real server on 127.0.0.1 until /frame.jpg answers
with a JPEG and /chart.svg with the chart; the seconds are counted from the process's
start. It prints them per run, their p50 and max, and how far the model's training had got
(it goes on in the background). Target (issue 15): within 3 s. Whether Python keeps its
bytecode (PYTHONDONTWRITEBYTECODE unset, the default) is said: without it every start
compiles Eva's sources again.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

EVA = Path(sys.executable).with_name("eva")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=2) as answer:
        return answer.read()


def one_run(timeout_s: float = 60.0) -> tuple[float, dict]:
    """(seconds until camera and chart are served, the page's training job then)."""
    with tempfile.TemporaryDirectory(prefix="eva-bench-data-") as data:
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        started = time.perf_counter()
        process = subprocess.Popen(
            [str(EVA), "demo", "--dashboard", "--port", str(port), "--data-dir", data],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            while time.perf_counter() - started < timeout_s:
                try:
                    page = json.loads(get(base + "/api/dashboard"))
                    if page["frame_index"] >= 0 and get(base + "/frame.jpg")[:2] == b"\xff\xd8":
                        if b"<svg" in get(base + "/chart.svg"):
                            seconds = time.perf_counter() - started
                            return seconds, (page["jobs"] or [{}])[0]
                except OSError:
                    pass
                time.sleep(0.02)
            raise SystemExit(f"no camera and chart within {timeout_s} s")
        finally:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    seconds = []
    for k in range(args.runs):
        took, job = one_run()
        seconds.append(took)
        done = f"{job.get('done')} of {job.get('total')}" if job else "no training"
        print(f"run {k + 1}: camera and chart after {took:.2f} s (model training at {done})")
    load = os.getloadavg()[0]
    print(
        f"eva demo --dashboard, empty data dir: p50 {np.median(seconds):.2f} s, "
        f"max {max(seconds):.2f} s over {args.runs} runs (target 3 s; load average {load:.1f}; "
        f"bytecode {'not ' if os.environ.get('PYTHONDONTWRITEBYTECODE') else ''}kept)"
    )


if __name__ == "__main__":
    main()
