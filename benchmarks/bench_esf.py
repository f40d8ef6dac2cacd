"""ESF speed and agreement: ours against PCL's pcl::ESFEstimation on the same clouds.

    python benchmarks/bench_esf.py [--rounds 15]

Clouds: milk.pcd (13,704 points, shared data) and a view of about 5k points rendered
from the procedural mug. Ours and PCL's are timed alternately, one run each per round,
so a busy machine slows both alike. Printed: the medians (wall clock and CPU time, one
core each) and the ratios ours/PCL (target < 1; PCL's anchor here: 11-13 ms on
milk.pcd, about 9.5 ms on a 5k view), our first call in a fresh process (numba
compiling, or loading its cache), and the agreement in L1 distance: PCL to PCL (PCL
reseeds from the clock, issue: 0.05-0.08), ours to PCL, and our mean to PCL's mean.

PCL's figures come from benchmarks/pcl_esf/esf_ref.cpp, compiled here when libpcl-dev
is installed; without it the script says why and prints our figures only.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.esf import EsfSettings, esf  # noqa: E402
from perception.pointcloud import Cloud, read_cloud, write_pcd  # noqa: E402
from perception.procedural_objects import make_object  # noqa: E402
from perception.render_views import ViewSettings, render_views  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "objects"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/objects")
SOURCE = ROOT / "benchmarks" / "pcl_esf" / "esf_ref.cpp"
PCL_ANCHOR_MS = {"milk.pcd": "11-13", "5k view": "9.5"}


def build_pcl() -> tuple[Path | None, str]:
    """The compiled reference program, or None and the reason it could not be built."""
    if shutil.which("g++") is None or shutil.which("pkg-config") is None:
        return None, "g++ or pkg-config is missing"
    flags = subprocess.run(
        ["pkg-config", "--cflags", "--libs", "pcl_features", "pcl_io"],
        capture_output=True,
        text=True,
    )
    if flags.returncode != 0:
        return None, "PCL (libpcl-dev) is not installed"
    binary = Path(tempfile.gettempdir()) / "eva_bench_esf_ref"
    if not binary.exists() or binary.stat().st_mtime < SOURCE.stat().st_mtime:
        build = subprocess.run(
            ["g++", "-O2", "-std=c++17", str(SOURCE), "-o", str(binary), *flags.stdout.split()],
            capture_output=True,
            text=True,
        )
        if build.returncode != 0:
            return None, f"compiling {SOURCE.name} failed: {build.stderr.strip()[-300:]}"
    return binary, ""


def pcl_runs(binary: Path, path: Path, repeats: int) -> tuple[list[np.ndarray], float, float]:
    """PCL's histograms (reseeded between repeats) and its mean compute time, wall and CPU ms."""
    command = [str(binary), str(path), str(repeats)] + (["reseed"] if repeats > 1 else [])
    run = subprocess.run(command, capture_output=True, text=True, check=True)
    out = run.stdout.splitlines()
    hists = [np.array(line.split(), float) for line in out if not line.startswith("ms")]
    return hists, float(out[-1].split()[1]), float(run.stderr.split()[-1])


def first_call_ms() -> tuple[float, float]:
    """Import and first ESF in a fresh process: numba compiles, or loads its cache."""
    code = (
        "import time, numpy as np; t = time.perf_counter(); from perception.esf import esf;"
        "u = time.perf_counter(); esf(np.random.default_rng(0).normal(size=(500, 3)));"
        "print((u - t) * 1000, (time.perf_counter() - u) * 1000)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout.split()
    return float(out[0]), float(out[1])


def clouds() -> list[tuple[str, np.ndarray]]:
    found = []
    milk = DATA / "clouds" / "milk.pcd"
    if milk.exists():
        found.append(("milk.pcd", read_cloud(milk).finite().points))
    else:
        print(f"milk.pcd skipped: {milk} is absent (shared data not laid out here)")
    views = render_views(make_object("mug"), ViewSettings(views=6))
    found.append(("5k view", min(views, key=lambda c: abs(len(c) - 5000)).points))
    return found


def bench(name: str, points: np.ndarray, binary: Path | None, rounds: int, tmp: Path) -> None:
    path = tmp / "cloud.pcd"
    write_pcd(Cloud(points), path)
    esf(points)  # compiled code loaded and caches warm before timing
    ours, ours_cpu, theirs, theirs_cpu = [], [], [], []
    for r in range(rounds):
        wall, cpu = time.perf_counter(), time.process_time()
        esf(points, EsfSettings(seed=r))
        ours.append((time.perf_counter() - wall) * 1000)
        ours_cpu.append((time.process_time() - cpu) * 1000)
        if binary is not None:
            wall, cpu = pcl_runs(binary, path, 1)[1:]
            theirs.append(wall)
            theirs_cpu.append(cpu)
    line = (
        f"{name:9s} {len(points):6d} points: ours {np.median(ours):6.1f} ms"
        f" (cpu {np.median(ours_cpu):5.1f} ms)"
    )
    if theirs:
        line += (
            f", PCL {np.median(theirs):6.1f} ms (cpu {np.median(theirs_cpu):5.1f} ms; anchor"
            f" {PCL_ANCHOR_MS[name]} ms unloaded), ratio ours/PCL"
            f" {np.median(ours) / np.median(theirs):.2f} (cpu"
            f" {np.median(ours_cpu) / np.median(theirs_cpu):.2f}; target < 1)"
        )
    print(line, flush=True)
    if binary is None:
        return
    pcl = pcl_runs(binary, path, 3)[0]  # three runs a second apart: PCL seeds from time()
    mine = [esf(points, EsfSettings(seed=s)) for s in range(3)]
    pairs = ((0, 1), (0, 2), (1, 2))
    pcl_pcl = np.mean([np.abs(pcl[i] - pcl[j]).sum() for i, j in pairs])
    ours_pcl = np.mean([np.abs(o - p).sum() for o in mine for p in pcl])
    means = np.abs(np.mean(mine, 0) - np.mean(pcl, 0)).sum()
    print(
        f"{'':9s} agreement L1: PCL-PCL {pcl_pcl:.3f}, ours-PCL {ours_pcl:.3f}"
        f" ({ours_pcl / pcl_pcl:.2f} x PCL-PCL; test allows 1.3 x + 0.01),"
        f" mean-vs-mean {means:.3f} (test: < PCL-PCL)",
        flush=True,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="timed runs of each ESF per cloud")
    args = parser.parse_args()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"== ESF, ours vs PCL (load average {load} on {os.cpu_count()} cores)")
    imported, first = first_call_ms()
    print(
        f"fresh process: import {imported:.0f} ms, first ESF {first:.0f} ms (numba compile/cache)"
    )
    binary, why = build_pcl()
    if binary is None:
        print(f"PCL parts skipped: {why}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, points in clouds():
            bench(name, points, binary, args.rounds, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
