"""`eva eval faces`: recognition accuracy, speed and open-set rejection on a folder of people.

DIR holds one folder per person. Each seed splits every person's images in half
(enroll / test); `--strangers K` holds K people out of enrollment to measure how
often a stranger is accepted as someone (far; null without a stranger's face) and a
known face is accepted with the right name (tar). The crops are what the app stores;
each method preprocesses them its own way (`--illumination` overrides its lighting
step). predict_ms is one face at a time, as "who am I" asks.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common, tell_left_out
from app.cli_args import whole
from app.commands.people import IMAGE_SUFFIXES
from app.json_out import strict_json

if TYPE_CHECKING:
    import numpy as np

# perception.recognizer's METHODS and perception.face_crops' ILLUMINATION, written out so
# that building the parser imports no OpenCV; tests/test_cli.py checks they agree.
METHODS = ("eigen", "fisher", "lbph")
ILLUMINATION = ("none", "clahe", "tan_triggs")


def register(cli: Commands) -> None:
    faces = cli.eval.add_parser("faces", help="face recognition on a folder of people")
    add_common(faces)
    faces.add_argument("--dataset", required=True, metavar="DIR")
    faces.add_argument("--method", choices=(*METHODS, "all"), default="all")
    faces.add_argument("--split", choices=("half",), default="half")
    faces.add_argument("--seeds", type=whole(1, 100), default=5)
    faces.add_argument("--detect", action="store_true", help="detect faces first (photos)")
    faces.add_argument("--strangers", type=int, default=0, metavar="K")
    faces.add_argument(
        "--illumination", choices=ILLUMINATION, help="lighting step (default: the method's own)"
    )
    faces.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    faces.add_argument("--plot", metavar="OUT.png", help="write the confusion matrix")
    faces.set_defaults(handler=_eval_faces)


def load_dataset(
    root: str | Path, detect: bool = False, skipped: list[str] | None = None
) -> dict[str, list[np.ndarray | None]]:
    """Crops per person (None where --detect found no face); errors name the bad file.

    Given `skipped`, an unreadable image is left out instead of an error, and so are other
    files and people with fewer than two images, each with a message naming it and why.
    """
    import cv2

    from hardware.image_files import ImageFileError, read_image
    from perception.face_crops import FaceCropper
    from perception.face_detector import FaceDetector

    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"face data set {root}: not a folder")
    cropper = FaceCropper(align=detect)
    detector = FaceDetector(full_frame_scale=1.0) if detect else None
    suffixes = ", ".join(sorted(IMAGE_SUFFIXES))
    people = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        crops = []
        for path in sorted(p for p in folder.iterdir() if p.name[0] != "."):
            if path.suffix.lower() not in IMAGE_SUFFIXES:
                if skipped is not None:
                    skipped.append(f"{path}: not an image file ({suffixes})")
                continue
            try:
                gray = read_image(path, cv2.IMREAD_GRAYSCALE)
            except ImageFileError as err:
                if skipped is None:
                    raise
                skipped.append(str(err))
                continue
            if detector is None:
                crops.append(cropper.normalise(gray))
                continue
            found = detector.detect(gray)
            box = max(found, key=lambda d: d.box.area).box if found else None
            crops.append(cropper.crop(gray, box).image if box else None)
        if len(crops) >= 2:
            people[folder.name] = crops
        elif skipped is not None:
            skipped.append(f"{folder}: fewer than 2 usable images ({len(crops)}); person left out")
    if len(people) < 2:
        raise ValueError(f"face data set {root}: needs two or more folders with 2+ images each")
    return people


def evaluate(
    people: dict[str, list[np.ndarray | None]],
    method: str,
    seeds: int = 5,
    strangers: int = 0,
    illumination: str | None = None,
    first_seed: int = 0,
    settings: dict | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict:
    """Mean figures over seeds first_seed, first_seed + 1, ..., plus the confusion matrix
    of the last seed; `settings` go to FaceRecognizer as they are; `progress(done, seeds,
    what)` after each seed."""
    import numpy as np

    from perception.recognizer import PREPROCESSING, FaceRecognizer

    preprocessing = (
        None if illumination is None else replace(PREPROCESSING[method], illumination=illumination)
    )
    names = sorted(people)
    if strangers < 0:
        raise ValueError(f"--strangers {strangers}: the people held out are 0 or more")
    if strangers >= len(names) - 1:
        raise ValueError(f"--strangers {strangers}: leaves fewer than two people to enroll")
    acc, tar, far, train_s, predict_ms = [], [], [], [], []
    confusion = np.zeros((len(names), len(names) + 1), int)  # last column: rejected
    for seed in range(first_seed, first_seed + seeds):
        if progress is not None:
            progress(seed - first_seed, seeds, f"{method}, seed {seed}")
        rng = np.random.default_rng(seed)
        held_out = set(rng.choice(names, strangers, replace=False)) if strangers else set()
        X, Xt = [], []
        for name in names:
            if name in held_out:
                continue
            images = [people[name][i] for i in rng.permutation(len(people[name]))]
            half = len(images) // 2
            X += [(im, name) for im in images[:half] if im is not None]
            Xt += [(im, name) for im in images[half:]]
        X, y = [im for im, _ in X], [n for _, n in X]
        started = time.perf_counter()
        options = {"preprocessing": preprocessing, **(settings or {})}
        model = FaceRecognizer(method, **options).fit(X, y)
        train_s.append(time.perf_counter() - started)
        found = [(im, n) for im, n in Xt if im is not None]
        closed = model.predict_closed([im for im, _ in found])
        started = time.perf_counter()
        open_set = np.array([model.identify([im])[0].name for im, _ in found], dtype=object)
        predict_ms.append((time.perf_counter() - started) * 1000 / max(len(found), 1))
        # A test image where --detect found no face counts against both figures.
        truth = np.array([n for _, n in found], dtype=object)
        acc.append(np.sum(closed == truth) / len(Xt))
        tar.append(np.sum(open_set == truth) / len(Xt))
        faces = [im for n in held_out for im in people[n] if im is not None]
        if faces:
            far.append(float(np.mean([p in model.classes_ for p in model.predict(faces)])))
        if seed == first_seed + seeds - 1:
            confusion[:] = 0
            for t, p in zip(truth, open_set, strict=True):
                col = names.index(p) if p in names else len(names)
                confusion[names.index(t), col] += 1
    figures = {
        "accuracy": float(np.mean(acc)),
        "train_s": float(np.mean(train_s)),
        "predict_ms": float(np.mean(predict_ms)),
        # far is undefined (None, JSON's null) with no stranger's face to accept
        "open_set": {"tar": float(np.mean(tar)), "far": float(np.mean(far)) if far else None},
    }
    return {"figures": figures, "confusion": confusion, "names": names}


def plot_confusion(confusion: np.ndarray, names: list[str], path: str | Path) -> None:
    """The confusion matrix as an image: rows true people, columns answers (last: rejected)."""
    import cv2
    import numpy as np

    cell = max(4, 600 // max(confusion.shape))
    rows = confusion / np.maximum(confusion.sum(axis=1, keepdims=True), 1)
    image = cv2.resize(
        (255 * (1 - rows)).astype(np.uint8), None, fx=cell, fy=cell, interpolation=cv2.INTER_NEAREST
    )
    image = cv2.applyColorMap(image, cv2.COLORMAP_BONE)
    image = cv2.copyMakeBorder(image, 30, 0, 0, 0, cv2.BORDER_CONSTANT, value=(255, 255, 255))
    cv2.putText(
        image,
        f"{len(names)} people x answers (last column: Unknown)",
        (5, 20),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 0, 0),
        1,
    )
    if not cv2.imwrite(str(path), image):
        raise OSError(f"cannot write the plot {path}")


def _eval_faces(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise ValueError(f"--seeds {args.seeds}: needs at least one seed")
    skipped: list[str] = []
    try:
        people = load_dataset(args.dataset, args.detect, skipped)
    finally:  # also before the error of a data set with too few people left
        tell_left_out(skipped, args.dataset)
    from app.progress import TerminalBar

    methods = METHODS if args.method == "all" else (args.method,)
    bar = TerminalBar("evaluating", unit="seed")
    results = {}
    for k, m in enumerate(methods):

        def progress(done: int, seeds: int, what: str, before: int = k * args.seeds) -> None:
            bar(before + done, len(methods) * seeds, what)

        results[m] = evaluate(
            people, m, args.seeds, args.strangers, args.illumination, progress=progress
        )
    bar.finish()
    report = {"methods": {m: r["figures"] for m, r in results.items()}}
    for m, f in report["methods"].items():
        o = f["open_set"]
        far = "-" if o["far"] is None else f"{o['far']:.3f}"
        print(
            f"{m:>6}: accuracy {f['accuracy']:.3f}  tar {o['tar']:.3f}  far {far}  "
            f"train {f['train_s']:.2f} s  predict {f['predict_ms']:.2f} ms/face"
        )
    if args.json:
        text = strict_json(report, indent=2)
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    if args.plot:
        last = results[methods[0]]
        plot_confusion(last["confusion"], last["names"], args.plot)
    return 0
