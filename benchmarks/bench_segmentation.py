"""Segmentation benchmark: object IoU on the labelled mOSD clouds, touching objects, ms per cloud.

    python benchmarks/bench_segmentation.py [--clouds DIR] [--repeats 5]

Scores each true object by the IoU of its best-matching segment (`eva eval
segmentation`'s figure), over all clouds and separately over the learn* clouds
(the only ones the defaults were chosen on) and the test* clouds; then over the
objects that touch another one (ground-truth points within 1 cm of another
object's) and those that stand apart. The thesis's method (12 mm plane band,
Euclidean clustering, nothing else) is measured alongside. Time is the median of
`--repeats` runs of `segment` per cloud; on a machine shared with other jobs, run
it with OPENBLAS_NUM_THREADS=1 so that numpy's threads do not fight theirs.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.pointcloud import Cloud, read_cloud  # noqa: E402
from perception.segmentation import SegmentSettings, object_iou, segment  # noqa: E402

CLOUDS = Path("/work/shared/data/objects/clouds")
TARGET_IOU = 0.8
TOUCH_M = 0.01
# Thesis 5.2: every point in the RANSAC band is table, a cluster is an object
THESIS = replace(SegmentSettings(), table_sigmas=np.inf, container_gap_m=0.0, split_touching=False)


def touching(cloud: Cloud) -> list[bool]:
    """Per true object (in object_iou's order): does it come within TOUCH_M of another one?"""
    truth = cloud.labels.astype(np.int64)
    obj = np.where(truth >= 20, truth // 10, 0)
    ids = np.unique(obj[obj > 0])
    result = []
    for o in ids:
        others = cKDTree(cloud.points[(obj > 0) & (obj != o)])
        distance, _ = others.query(cloud.points[obj == o], distance_upper_bound=TOUCH_M)
        result.append(bool(np.isfinite(distance).any()))
    return result


def measure(clouds: dict[str, Cloud], settings: SegmentSettings, repeats: int) -> dict:
    scores, ms = {}, {}
    for name, cloud in clouds.items():
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            labels = segment(cloud, settings).labels
            times.append((time.perf_counter() - start) * 1000)
        scores[name] = object_iou(cloud.labels.astype(np.int64), labels)
        ms[name] = float(np.median(times))
    return {"scores": scores, "ms": ms}


def report(title: str, run: dict, touch: dict[str, list[bool]]) -> None:
    scores = run["scores"]

    def mean_of(names, keep=lambda t: True) -> str:
        values = [s for n in names for s, t in zip(scores[n], touch[n], strict=True) if keep(t)]
        return f"{np.mean(values):.3f} ({len(values)} objects)" if values else "-"

    learn = [n for n in scores if "learn" in n]
    test = [n for n in scores if "test" in n]
    print(f"\n== {title}")
    for name, values in scores.items():
        marks = " ".join(
            f"{v:.2f}{'*' if t else ''}" for v, t in zip(values, touch[name], strict=True)
        )
        print(f"  {name:14s} {np.mean(values):.3f}  {run['ms'][name]:6.0f} ms   [{marks}]")
    overall = np.mean([s for v in scores.values() for s in v])
    print(
        f"  mean_object_iou all {mean_of(scores)}: {overall / TARGET_IOU:.2f} x target {TARGET_IOU}"
    )
    print(f"  learn {mean_of(learn)}   test {mean_of(test)}")
    print(f"  touching* {mean_of(scores, bool)}   apart {mean_of(scores, lambda t: not t)}")
    organised = [run["ms"][n] for n in scores if run["organised"][n]]
    print(
        f"  ms per cloud: median {np.median(list(run['ms'].values())):.0f}"
        f" (640x480 organised: {np.median(organised):.0f})"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clouds", type=Path, default=CLOUDS)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    paths = sorted(args.clouds.glob("mosd_*.pcd"))
    if not paths:
        print(f"no labelled mOSD clouds in {args.clouds}: nothing to measure")
        return 0
    clouds = {p.stem.removeprefix("mosd_"): read_cloud(p) for p in paths}
    touch = {name: touching(cloud) for name, cloud in clouds.items()}
    for title, settings in (("Eva", SegmentSettings()), ("thesis method", THESIS)):
        run = measure(clouds, settings, args.repeats)
        run["organised"] = {n: c.organised for n, c in clouds.items()}
        report(title, run, touch)
    return 0


if __name__ == "__main__":
    sys.exit(main())
