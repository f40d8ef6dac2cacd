"""The live follow pipeline at 30 Hz with follow.depth off and on, in one run (issue 13:
>= 0.99 of frames kept with depth on), and what one depth frame and its people cost.

    python benchmarks/bench_follow_depth.py [--seconds 30]

The loop is app/capture.py measure_pipeline (the walking person, the demo's table, the
live schedule: background scans), with the simulated depth camera seeing the same world.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from app.capture import measure_pipeline
from app.preload import preload
from geometry import Pinhole
from hardware.sim import walk_scenario
from hardware.sim.depth import SimulatedDepthCamera
from perception.face_body import FaceBody

FPS = 30.0
TARGET_TRACKED = 0.99


def depth_frame_ms(frames: int = 30, seed: int = 0) -> tuple[float, float]:
    """Median ms of one depth frame's render and of FaceBody.update (people, regions)."""
    world = walk_scenario(seed)
    world.step(5.0)
    world.head.open()
    sensor = SimulatedDepthCamera(None, world.head.position, world=world, seed=seed)
    sensor.open()
    fusion = FaceBody(Pinhole.from_fov(640, 480, (58.0, 45.0)))
    fusion.update(sensor.read().points)  # imports and HOG's first call
    render, fuse = [], []
    for _ in range(frames):
        start = time.perf_counter()
        points = sensor.read().points
        middle = time.perf_counter()
        fusion.update(points)
        render.append(middle - start)
        fuse.append(time.perf_counter() - middle)
    return 1000 * float(np.median(render)), 1000 * float(np.median(fuse))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0)
    args = parser.parse_args()
    preload()
    render, fuse = depth_frame_ms()
    print(f"one depth frame: render {render:.1f} ms, people and head regions {fuse:.1f} ms")
    print(
        f"pipeline, {args.seconds:.0f} s each at 30 Hz, 640x480, walking person "
        f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )
    for depth in (False, True):
        figures = measure_pipeline(seconds=args.seconds, depth=depth)
        kept = figures["tracked_fraction"]
        print(
            f"  follow.depth {'on ' if depth else 'off'}: kept {kept:.4f} (/ {TARGET_TRACKED}: "
            f"{kept / TARGET_TRACKED:.2f}), latency p50 {figures['latency_ms_p50']} ms, "
            f"p95 {figures['latency_ms_p95']} ms, cpu {figures['cpu_percent']}%"
        )


if __name__ == "__main__":
    main()
