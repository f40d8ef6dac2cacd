"""Objects benchmark: classification accuracy from meshes, novel views and novel instances.

Prints each measured figure next to the issue's anchor (PCL 1.13's ESF + a random
forest on the same meshes) and target:

    python benchmarks/bench_objects.py [--views 40] [--poses likeliest|sampled] [--workers 2]
        [--seeds 3] [--cache DIR] [--stretch F ...]

The figures use the same splits, seeds and view cache as `eva eval objects` (the first
run renders every mesh, later runs read the cache). ESF speed and agreement with PCL:
benchmarks/bench_esf.py; segmentation: benchmarks/bench_segmentation.py.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.commands.objects import CACHE, score, split  # noqa: E402
from perception.esf import EsfSettings  # noqa: E402
from perception.object_classifier import (  # noqa: E402
    ESF_COLUMNS,
    STRETCHES,
    Descriptors,
    describe_dataset,
    mesh_dataset,
    stretched_copies,
)
from perception.render_views import ViewSettings  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "objects"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/objects")
ANCHOR = {"views": 0.967, "instances": 0.788}
TARGET = {"views": 0.97, "instances": 0.85}


def bench_accuracy(
    views: ViewSettings, workers: int, cache: str | None, seeds: int, stretches: tuple[float, ...]
) -> None:
    items = mesh_dataset(DATA / "meshes")
    copies = stretched_copies(items, stretches)
    start = time.time()
    data = describe_dataset(items + copies, views, EsfSettings(), cache, workers)
    print(
        f"\n== classification ({len(items)} meshes x {views.views} views, {views.poses} poses, "
        f"{np.mean(data.points[data.original]):.0f} points per view, training copies stretched"
        f" {', '.join(map(str, stretches)) or 'none'}; described in {time.time() - start:.0f} s)"
    )
    # the same split with the (pooled) ESF alone, one seed, shows what shape features add
    esf_only = Descriptors(data.items, data.X[:, :ESF_COLUMNS], data.mesh, data.points)
    for how in ("views", "instances"):
        for name, part, count in (("ESF + shape", data, seeds), ("ESF alone", esf_only, 1)):
            runs = []
            for seed in range(count):
                train, test = split(part, how, seed)
                runs.append(score(part, train, part, test, seed))
            mca = [r[1] for r in runs]
            print(
                f"--split {how:9s} {name:11s}: mean class accuracy {np.mean(mca):.3f}"
                f" +- {np.std(mca):.3f} (seeds 0-{count - 1}), accuracy"
                f" {np.mean([r[0] for r in runs]):.3f}; anchor {ANCHOR[how]:.3f},"
                f" target >= {TARGET[how]:.2f}"
            )
            worst = sorted(runs[0][2].items(), key=lambda kv: kv[1])[:4]
            print("   weakest classes (seed 0):", ", ".join(f"{c} {a:.2f}" for c, a in worst))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--poses", choices=("likeliest", "sampled"), default=ViewSettings.poses)
    parser.add_argument("--cache", default=str(CACHE), help="rendered views and their ESF")
    parser.add_argument("--stretch", type=float, nargs="+", default=STRETCHES, metavar="F")
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"objects data absent ({DATA}): nothing to measure")
        return 0
    views = ViewSettings(views=args.views, poses=args.poses)
    bench_accuracy(views, args.workers, args.cache, args.seeds, tuple(args.stretch))
    return 0


if __name__ == "__main__":
    sys.exit(main())
