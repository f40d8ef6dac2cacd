"""How long `eva --help` and `eva people list` take, for the code as it is and for the code
before the command modules imported lazily, measured in one run.

    python benchmarks/bench_startup.py [--runs 15] [--old REV]

The old code is a temporary `git worktree` of REV (default: the commit before the lazy
imports), removed at the end. Both run with this interpreter and `PYTHONPATH` pointing at
their tree, from an empty folder, with `EVA_DATA_DIR` in a temporary folder; runs of old
and new alternate, so a load that comes and goes hits both alike. Target (issue 15):
p50 <= 0.3 s for both commands.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OLD = "2ee612e^"  # the last commit whose command modules imported everything at the top
COMMANDS = (("--help",), ("people", "list"))
# `eva ARGS`, as the installed script runs it, but importing `app` from PYTHONPATH's tree
EVA = "import sys; sys.argv[0] = 'eva'; from app.cli import main; sys.exit(main())"


def run_eva(tree: Path, args: tuple[str, ...], env: dict[str, str], cwd: Path) -> float:
    """Wall seconds of one `eva ARGS` in a fresh interpreter on `tree`'s code."""
    started = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", EVA, *args],
        env={**env, "PYTHONPATH": str(tree)},
        cwd=cwd,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - started


def app_of(tree: Path, env: dict[str, str], cwd: Path) -> Path:
    """Where the interpreter finds `app` with PYTHONPATH on `tree` (the editable install of
    the main tree must not win)."""
    found = subprocess.run(
        [sys.executable, "-c", "import app; print(app.__file__)"],
        env={**env, "PYTHONPATH": str(tree)},
        cwd=cwd,
        check=True,
        capture_output=True,
        text=True,
    )
    return Path(found.stdout.strip()).parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=15, help="timed runs of each (15)")
    parser.add_argument("--old", default=OLD, metavar="REV", help=f"the old code (default {OLD})")
    args = parser.parse_args()
    old_rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", args.old],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="eva-startup-") as tmp:
        tmp = Path(tmp)
        old_tree, cwd, data = tmp / "old", tmp / "cwd", tmp / "data"
        cwd.mkdir()
        env = {**os.environ, "EVA_DATA_DIR": str(data)}
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old_tree), old_rev],
            check=True,
            capture_output=True,
        )
        try:
            trees = {f"old ({old_rev})": old_tree, "new (working tree)": ROOT}
            for name, tree in trees.items():
                assert app_of(tree, env, cwd) == tree / "app", f"{name}: app not from {tree}"
            load_before = os.getloadavg()
            times = {(name, c): [] for name in trees for c in COMMANDS}
            for k in range(args.runs + 1):  # the first round compiles .pyc files and the db
                for command in COMMANDS:
                    for name, tree in trees.items():
                        seconds = run_eva(tree, command, env, cwd)
                        if k > 0:
                            times[name, command].append(seconds)
            load_after = os.getloadavg()
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_tree)],
                check=True,
            )
    print(f"{args.runs} runs each, {os.cpu_count()} cores; python {sys.version.split()[0]}")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} (1 min)")
    for command in COMMANDS:
        print(f"eva {' '.join(command)}:")
        p50 = {}
        for name in trees:
            seconds = times[name, command]
            p50[name] = float(np.percentile(seconds, 50))
            p95 = float(np.percentile(seconds, 95))
            print(f"  {name:<20} p50 {p50[name]:.3f} s  p95 {p95:.3f} s")
        old, new = p50.values()
        print(f"  old / new p50: {old / new:.1f}x  (target: new p50 <= 0.3 s)")


if __name__ == "__main__":
    main()
