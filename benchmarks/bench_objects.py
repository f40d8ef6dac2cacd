"""Objects benchmark: ESF speed and agreement vs PCL, classification accuracy, segmentation IoU.

Prints each measured figure next to the issue's anchor (PCL 1.13's ESF + a random
forest on the same meshes) and target:

    python benchmarks/bench_objects.py [--views 40] [--workers 2] [--cache DIR] [--skip-pcl]

PCL's figures come from benchmarks/pcl_esf/esf_ref.cpp, compiled here when
libpcl-dev is installed; both ESFs are timed alternately on the same cloud so a
busy machine slows both alike.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.commands.objects import score, split  # noqa: E402
from perception.esf import EsfSettings, esf  # noqa: E402
from perception.meshes import load_mesh, resting_pose  # noqa: E402
from perception.object_classifier import describe_dataset, mesh_dataset  # noqa: E402
from perception.pointcloud import Cloud, read_cloud, write_pcd  # noqa: E402
from perception.render_views import ViewSettings, render_views  # noqa: E402
from perception.segmentation import SegmentSettings, object_iou, segment  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "objects"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/objects")
ANCHOR = {"views": 0.967, "instances": 0.788}
TARGET = {"views": 0.97, "instances": 0.85, "iou": 0.8}


def build_pcl() -> Path | None:
    flags = subprocess.run(
        ["pkg-config", "--cflags", "--libs", "pcl_features", "pcl_io"],
        capture_output=True,
        text=True,
    )
    if flags.returncode != 0 or shutil.which("g++") is None:
        return None
    binary = Path(tempfile.gettempdir()) / "eva_esf_ref"
    source = ROOT / "benchmarks" / "pcl_esf" / "esf_ref.cpp"
    if not binary.exists() or binary.stat().st_mtime < source.stat().st_mtime:
        subprocess.run(
            ["g++", "-O2", "-std=c++17", str(source), "-o", str(binary), *flags.stdout.split()],
            check=True,
        )
    return binary


def pcl_runs(binary: Path, path: Path, repeats: int) -> tuple[list[np.ndarray], float]:
    out = subprocess.run(
        [str(binary), str(path), str(repeats)], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    hists = [np.array(line.split(), float) for line in out if not line.startswith("ms")]
    return hists, float(out[-1].split()[1])


def bench_esf(binary: Path | None, rounds: int = 5) -> None:
    milk = read_cloud(DATA / "clouds" / "milk.pcd").finite()
    mug = resting_pose(load_mesh(DATA / "meshes" / "mug" / "m504.obj"))
    view = min(render_views(mug, ViewSettings(views=6)), key=lambda c: abs(len(c) - 5000))
    print("== ESF (ms per cloud; PCL timed alternately on the same cloud)")
    for name, cloud, pcl_anchor in (("milk.pcd", milk, "11-13"), ("5k view", view, "9.5")):
        esf(cloud.points)  # warm up
        ours, theirs = [], []
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "c.pcd"
            write_pcd(Cloud(cloud.points), path)
            for r in range(rounds):
                start = time.perf_counter()
                esf(cloud.points, EsfSettings(seed=r))
                ours.append((time.perf_counter() - start) * 1000)
                if binary is not None:
                    theirs.append(pcl_runs(binary, path, 1)[1])
        line = f"{name:9s} {len(cloud):6d} points: ours {np.median(ours):7.1f} ms"
        if theirs:
            line += f", PCL {np.median(theirs):7.1f} ms (anchor {pcl_anchor} ms unloaded)"
            line += f", ratio ours/PCL {np.median(ours) / np.median(theirs):.2f} (target < 1)"
        print(line)
    if binary is None:
        print("PCL not installed: no speed ratio or agreement")
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "milk.pcd"
        write_pcd(Cloud(milk.points), path)
        pcl = []
        for _ in range(3):  # PCL reseeds from time(): one run per second
            pcl += pcl_runs(binary, path, 1)[0]
            time.sleep(1.05)
    mine = [esf(milk.points, EsfSettings(seed=s)) for s in range(3)]
    pairs = ((0, 1), (0, 2), (1, 2))
    pcl_pcl = np.mean([np.abs(pcl[i] - pcl[j]).sum() for i, j in pairs])
    ours_pcl = np.mean([np.abs(o - p).sum() for o in mine for p in pcl])
    print(
        f"agreement on milk.pcd: L1 PCL-PCL {pcl_pcl:.3f} (issue: 0.05-0.08), ours-PCL"
        f" {ours_pcl:.3f}, mean-vs-mean {np.abs(np.mean(mine, 0) - np.mean(pcl, 0)).sum():.3f}"
    )


def bench_accuracy(views: int, workers: int, cache: str | None, seeds: int) -> None:
    items = mesh_dataset(DATA / "meshes")
    start = time.time()
    data = describe_dataset(items, ViewSettings(views=views), EsfSettings(), cache, workers)
    print(
        f"\n== classification ({len(items)} meshes x {views} views, "
        f"{np.mean(data.points):.0f} points per view, described in {time.time() - start:.0f} s)"
    )
    for how in ("views", "instances"):
        runs = []
        for seed in range(seeds):
            train, test = split(data, how, seed)
            runs.append(score(data, train, data, test, seed))
        mca = [r[1] for r in runs]
        print(
            f"--split {how:9s}: mean class accuracy {np.mean(mca):.3f} +- {np.std(mca):.3f}"
            f" ({seeds} seeds), accuracy {np.mean([r[0] for r in runs]):.3f};"
            f" anchor {ANCHOR[how]:.3f}, target >= {TARGET[how]:.2f}"
        )
        worst = sorted(runs[0][2].items(), key=lambda kv: kv[1])[:4]
        print("   weakest classes:", ", ".join(f"{c} {a:.2f}" for c, a in worst))


def bench_segmentation() -> None:
    files = sorted((DATA / "clouds").glob("mosd_*.pcd"))
    clouds = [read_cloud(f) for f in files]
    print(f"\n== segmentation ({len(files)} labelled mOSD clouds)")
    for split_touching in (False, True):
        settings = replace(SegmentSettings(), split_touching=split_touching)
        scores, ms = [], []
        for cloud in clouds:
            start = time.perf_counter()
            labels = segment(cloud, settings).labels
            ms.append((time.perf_counter() - start) * 1000)
            scores += object_iou(cloud.labels.astype(np.int64), labels)
        print(
            f"split_touching={split_touching!s:5s}: mean_object_iou {np.mean(scores):.3f}"
            f" over {len(scores)} objects (target >= {TARGET['iou']}), {np.mean(ms):.0f} ms/cloud"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "eva_esf_cache"))
    parser.add_argument("--skip-pcl", action="store_true")
    parser.add_argument("--skip-accuracy", action="store_true")
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"objects data absent ({DATA}): nothing to measure")
        return 0
    bench_esf(None if args.skip_pcl else build_pcl())
    bench_segmentation()
    if not args.skip_accuracy:
        bench_accuracy(args.views, args.workers, args.cache, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
