"""Simulated depth camera benchmark: ms per 640x480 frame of the room and its people, with
and without the table, and the table alone as "what is this" has always seen it.

    python benchmarks/bench_sim_depth.py [--frames 200] [--seed 0]

Each case reads `--frames` frames while the world's people walk (the time steps by
1/30 s a frame) and the head stays still; it prints the median and 95th percentile
against the target of issue 13 (future code may read a depth frame every colour frame:
p95 < 15 ms for the room and people). On a machine shared with other jobs, run it with
OPENBLAS_NUM_THREADS=1 so that numpy's threads do not fight theirs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.tabletop import make_table_scene  # noqa: E402
from hardware.protocols import HeadPose  # noqa: E402
from hardware.sim.depth import SimulatedDepthCamera  # noqa: E402
from hardware.sim.scenarios import SECOND_PERSON, second_person, walk_scenario  # noqa: E402
from hardware.sim.world import Waypoint, World  # noqa: E402

TARGET_MS = 15.0
FPS = 30.0


def two_people(seed: int) -> World:
    """The walk scenario with a second person standing behind her to one side."""
    world = walk_scenario(seed)
    world.add_person(second_person([Waypoint(0.0, -15.0, 3.0, 2.6)], SECOND_PERSON))
    return world


def measure(camera: SimulatedDepthCamera, world: World | None, frames: int) -> np.ndarray:
    camera.open()
    camera.read()  # first-use costs (SciPy's import for the objects) are not per frame
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        camera.read()
        times.append((time.perf_counter() - start) * 1000)
        if world is not None:
            world.step(1 / FPS)
    return np.asarray(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    table = make_table_scene()
    level, down = HeadPose(0.0, -10.0), HeadPose(0.0, -25.0)
    cases = []
    world = two_people(args.seed)
    cases.append(("room + 2 people, head level", world, None, level))
    world = two_people(args.seed)
    world.table = table
    cases.append(("room + 2 people + table, head down", world, table, down))
    cases.append(("table only (no world), head down", None, table, down))
    print(f"ms per 640x480 frame, {args.frames} frames each (target p95 < {TARGET_MS:.0f} ms)")
    for name, world, scene, pose in cases:
        camera = SimulatedDepthCamera(scene, lambda p=pose: p, world=world, seed=args.seed)
        ms = measure(camera, world, args.frames)
        p50, p95 = np.percentile(ms, [50, 95])
        print(f"  {name:38s} p50 {p50:6.1f}  p95 {p95:6.1f}")


if __name__ == "__main__":
    main()
