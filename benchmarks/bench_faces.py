"""Face recognition figures against issue 3's targets, in one run.

AT&T half split over 5 seeds per method (against the cv2.face defaults baseline
and the targets), open set with 10 strangers, the time to identify one face at a
time against 11 people x 50 crops (as "who am I" asks), and the time to train when
a person with 50 crops joins 10 known. `--ablation` adds a row per measured choice
(each method without it); the choices were made on seeds 100-107
(`--first-seed 100 --seeds 8 --ablation` prints that sweep's figures), so the
issue's seeds 0-4 were not used to pick them.

    python benchmarks/bench_faces.py [--seeds 5] [--first-seed 0] [--ablation]
                                     [--dataset ../shared/data/faces/att]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from app.commands.faces_eval import evaluate, load_dataset
from app.config import FacesConfig
from perception.face_crops import Preprocessing
from perception.recognizer import METHODS, FaceRecognizer

BASELINE = {"eigen": 0.939, "fisher": 0.907, "lbph": 0.941}  # cv2.face defaults, raw images
TARGET = {"eigen": 0.96, "fisher": 0.96, "lbph": 0.97}
DEFAULT_METHOD = FacesConfig().method
# Each method without its measured choices: the subspace methods without shifted copies,
# at 16x16 and at 100x100 as cv2.face's defaults (100x100 with shifted copies is not tried:
# cv2.face's eigen-decomposition of 1800 crops that size takes minutes); LBPH with
# OpenCV's 8x8 cells or without comparing the query's mirror image.
UNSHIFTED = {
    "no shifted copies": {"shift": 0.0},
    "no shifted copies, 100x100": {"shift": 0.0, "preprocessing": Preprocessing()},
}
ABLATION = {
    "eigen": UNSHIFTED,
    "fisher": UNSHIFTED,
    "lbph": {"8x8 cells": {"lbp_grid": 8}, "no mirror query": {"mirror": False}},
}


def enrolled(people: dict, known: int = 10, crops: int = 50) -> tuple[list, list]:
    """Crops of known+1 people, `crops` each (AT&T's 10 images repeated with a little noise)."""
    rng = np.random.default_rng(0)
    X, y = [], []
    for name in sorted(people)[: known + 1]:
        for i in range(crops):
            base = people[name][i % len(people[name])].astype(np.int16)
            X.append(np.clip(base + rng.integers(-4, 5, base.shape), 0, 255).astype(np.uint8))
            y.append(name)
    return X, y


def enrollment_seconds(X: list, y: list, method: str, repeats: int = 3) -> float:
    """Median training time on everyone when the last person joins the others."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        FaceRecognizer(method).fit(X, y)
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def single_face_ms(
    X: list, y: list, stranger: np.ndarray, method: str, rounds: int = 5, repeats: int = 40
) -> float:
    """Milliseconds to identify one face against everyone enrolled (median of rounds)."""
    model = FaceRecognizer(method).fit(X, y)
    model.identify([stranger])  # warm-up
    times = []
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(repeats):
            model.identify([stranger])
        times.append((time.perf_counter() - started) * 1000 / repeats)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--ablation", action="store_true", help="each choice left out, too")
    root = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "faces" / "att"
    parser.add_argument("--dataset", default=str(root))
    args = parser.parse_args()
    people = load_dataset(args.dataset)
    seeds = dict(seeds=args.seeds, first_seed=args.first_seed)
    last = args.first_seed + args.seeds - 1
    print(
        f"AT&T half split, seeds {args.first_seed}-{last} ({len(people)} people); "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )
    print(
        f"{'method':>7} {'accuracy':>9} {'baseline':>9} {'ratio':>6} {'target':>7} "
        f"{'ratio':>6} {'train s':>8}"
    )
    for method in METHODS:
        f = evaluate(people, method, **seeds)["figures"]
        print(
            f"{method:>7} {f['accuracy']:9.3f} {BASELINE[method]:9.3f} "
            f"{f['accuracy'] / BASELINE[method]:6.3f} {TARGET[method]:7.2f} "
            f"{f['accuracy'] / TARGET[method]:6.3f} {f['train_s']:8.2f}"
        )
        for change, settings in ABLATION[method].items() if args.ablation else ():
            a = evaluate(people, method, settings=settings, **seeds)["figures"]["accuracy"]
            print(f"{'':>7} {a:9.3f}  with {change}")
    print(f"open set, 10 strangers (default method: {DEFAULT_METHOD})")
    for method in METHODS:
        o = evaluate(people, method, strangers=10, **seeds)["figures"]["open_set"]
        line = f"{method:>7}: tar {o['tar']:.3f}, far {o['far']:.3f}"
        if method == DEFAULT_METHOD:
            line += (
                f"  (targets tar >= 0.90, ratio {o['tar'] / 0.90:.3f}; "
                f"far <= 0.05, ratio {o['far'] / 0.05:.3f})"
            )
        print(line)
    X, y = enrolled(people)
    stranger = people[sorted(people)[-1]][0]
    print("one face at a time against 11 people x 50 crops; training when the 11th joins 10")
    for method in METHODS:
        single = single_face_ms(X, y, stranger, method)
        seconds = enrollment_seconds(X, y, method)
        print(
            f"{method:>7}: predict {single:.2f} ms (target <= 2 ms, ratio {single / 2:.3f}); "
            f"train {seconds:.2f} s (target <= 1 s, ratio {seconds:.3f})"
        )


if __name__ == "__main__":
    main()
