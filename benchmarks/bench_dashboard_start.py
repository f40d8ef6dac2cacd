"""How soon `eva demo --dashboard` shows its camera and chart on an empty data directory.

    python benchmarks/bench_dashboard_start.py [--runs 5]

Each run starts the real command on a fresh empty data directory (so the built-in object
model has to be trained) on a free port, reads the URL it prints (its token opens the
dashboard) and polls the real server on 127.0.0.1 until /frame.jpg answers with a JPEG and
/chart.svg with the chart; the seconds are counted from the process's start. It prints
them per run, their p50 and max, and how far the model's training had got
(it goes on in the background). Target (issue 15): within 3 s. Whether Python keeps its
bytecode (PYTHONDONTWRITEBYTECODE unset, the default) is said: without it every start
compiles Eva's sources again.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np

EVA = Path(sys.executable).with_name("eva")


def get(url: str, token: str) -> bytes:
    request = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(request, timeout=2) as answer:
        return answer.read()


def printed_url(process: subprocess.Popen) -> str:
    """The URL `eva ... --dashboard` prints at start ("eva: dashboard at URL"); the rest of
    its stderr is drained in a thread, so a full pipe never stalls Eva."""
    for line in process.stderr:
        if line.startswith("eva: dashboard at "):
            threading.Thread(target=process.stderr.read, daemon=True).start()
            return line.split(" at ", 1)[1].strip()
    raise SystemExit("eva ended without printing its dashboard URL")


def one_run(timeout_s: float = 60.0) -> tuple[float, dict]:
    """(seconds until camera and chart are served, the page's training job then)."""
    with tempfile.TemporaryDirectory(prefix="eva-bench-data-") as data:
        started = time.perf_counter()
        process = subprocess.Popen(
            [str(EVA), "demo", "--dashboard", "--port", "0", "--data-dir", data],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            url = urlsplit(printed_url(process))
            base, [token] = f"http://127.0.0.1:{url.port}", parse_qs(url.query)["token"]
            while time.perf_counter() - started < timeout_s:
                try:
                    page = json.loads(get(base + "/api/dashboard", token))
                    if page["frame_index"] >= 0 and get(base + "/frame.jpg", token)[:2] == (
                        b"\xff\xd8"
                    ):
                        if b"<svg" in get(base + "/chart.svg", token):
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
