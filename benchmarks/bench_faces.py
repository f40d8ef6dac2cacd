"""Face recognition figures against issue 3's targets, in one run.

AT&T half split over 5 seeds per method (against the cv2.face defaults baseline
and the targets), open set with 10 strangers for the default method, predict
time per face (over the test half in one batch, as `eva eval faces` measures, and
one face at a time against 11 people x 50 crops, as who_am_i asks), and the time to
train when a person with 50 crops joins 10 known.

    python benchmarks/bench_faces.py [--seeds 5] [--dataset ../shared/data/faces/att]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from app.commands.faces_eval import evaluate, load_dataset
from perception.recognizer import FaceRecognizer

BASELINE = {"eigen": 0.939, "fisher": 0.907, "lbph": 0.941}  # cv2.face defaults, raw images
TARGET = {"eigen": 0.96, "fisher": 0.96, "lbph": 0.97}
DEFAULT_METHOD = "lbph"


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


def single_face_ms(X: list, y: list, stranger: np.ndarray, method: str, repeats: int = 50) -> float:
    """Milliseconds to identify one face against everyone enrolled."""
    model = FaceRecognizer(method).fit(X, y)
    model.identify([stranger])  # warm-up
    started = time.perf_counter()
    for _ in range(repeats):
        model.identify([stranger])
    return (time.perf_counter() - started) * 1000 / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    root = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "faces" / "att"
    parser.add_argument("--dataset", default=str(root))
    args = parser.parse_args()
    people = load_dataset(args.dataset)
    print(f"AT&T half split, {args.seeds} seeds ({len(people)} people)")
    print(
        f"{'method':>7} {'accuracy':>9} {'baseline':>9} {'ratio':>6} {'target':>7} "
        f"{'ratio':>6} {'predict ms':>11} {'train s':>8}"
    )
    for method in ("eigen", "fisher", "lbph"):
        f = evaluate(people, method, args.seeds)["figures"]
        print(
            f"{method:>7} {f['accuracy']:9.3f} {BASELINE[method]:9.3f} "
            f"{f['accuracy'] / BASELINE[method]:6.3f} {TARGET[method]:7.2f} "
            f"{f['accuracy'] / TARGET[method]:6.3f} {f['predict_ms']:11.2f} {f['train_s']:8.2f}"
        )
    f = evaluate(people, DEFAULT_METHOD, args.seeds, strangers=10)["figures"]
    o = f["open_set"]
    print(
        f"open set, {DEFAULT_METHOD}, 10 strangers: tar {o['tar']:.3f} (target >= 0.90, ratio "
        f"{o['tar'] / 0.90:.3f}), far {o['far']:.3f} (target <= 0.05, ratio {o['far'] / 0.05:.3f})"
    )
    print(
        f"predict {f['predict_ms']:.2f} ms/face in a batch "
        f"(target <= 2 ms, ratio {f['predict_ms'] / 2:.3f})"
    )
    X, y = enrolled(people)
    single = single_face_ms(X, y, people[sorted(people)[-1]][0], DEFAULT_METHOD)
    print(
        f"predict one face at a time, 11 people x 50 crops: {single:.2f} ms "
        f"(target <= 2 ms, ratio {single / 2:.3f})"
    )
    seconds = enrollment_seconds(X, y, DEFAULT_METHOD)
    print(
        f"enrollment training, 50 crops joining 10 known people ({DEFAULT_METHOD}, median of 3): "
        f"{seconds:.2f} s (target <= 1 s, ratio {seconds:.3f})"
    )


if __name__ == "__main__":
    main()
