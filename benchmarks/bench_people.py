"""Where the depth people pipeline's time goes: ms per 640x480 frame for each stage of
perception/people_depth.py `detect_people`, beside the whole call.

    python benchmarks/bench_people.py [--frames 300] [--data DIR]

The frames are `eva bench people`'s (the shared people_rgbd set, else a rendered room).
Each stage's function is wrapped by a timer for the run, so the stages add up to a little
more than they cost unwrapped; `eva bench people` gives the pipeline's own p50 and p95
against the 33 ms target. On a machine shared with other jobs, run it with
OPENBLAS_NUM_THREADS=1 so that numpy's threads do not fight theirs.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import perception.people_depth as people_depth  # noqa: E402
from app.commands.people_detect import _bench_clouds  # noqa: E402

# (function, what it does); _head and hog_score run inside _candidate
STAGES = (
    ("_ground", "ground plane (RANSAC)"),
    ("_on_walls", "walls (RANSAC, regions)"),
    ("_pieces", "voxels, clusters, splits"),
    ("_candidate", "candidate tests, all"),
    ("_head", "  of which the head"),
    ("hog_score", "  of which HOG"),
)


def timed(spent: dict[str, list[float]], name: str) -> None:
    """Replace the module's `name` by the same function adding its time to `spent[name]`."""
    function = getattr(people_depth, name)

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            spent[name][-1] += (time.perf_counter() - start) * 1000

    setattr(people_depth, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--data", help="a folder of frames (as eva bench people --data)")
    args = parser.parse_args()
    clouds, what = _bench_clouds(args.data)
    spent: dict[str, list[float]] = defaultdict(list)
    for name, _ in STAGES:
        timed(spent, name)
    total = []
    for k in range(-1, args.frames):  # frame -1: imports and HOG's set-up, not counted
        for name, _ in STAGES:
            spent[name].append(0.0)
        start = time.perf_counter()
        people_depth.detect_people(clouds[k % len(clouds)])
        total.append((time.perf_counter() - start) * 1000)
    total = total[1:]
    print(f"{what}, {args.frames} frames: ms per frame, p50 / p95 / mean")
    for name, label in STAGES:
        row(label, spent[name][1:])
    row("whole call", total)


def row(label: str, ms: list[float]) -> None:
    ms = np.asarray(ms)
    print(f"  {label:26s} {np.median(ms):6.1f} {np.percentile(ms, 95):6.1f} {ms.mean():6.1f}")


if __name__ == "__main__":
    main()
