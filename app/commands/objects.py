"""`eva objects train|classify|segment|esf`, `eva eval segmentation`, `eva eval objects`."""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common, tell_left_out
from app.cli_args import whole
from app.json_out import emit, strict_json
from app.paths import data_dir

if TYPE_CHECKING:
    import numpy as np

    from hardware.depth_protocol import DepthFrame
    from perception.object_classifier import Descriptors, ObjectModel
    from perception.pointcloud import Cloud

# rendering and ESF are the slow part of an evaluation: they are kept here between runs,
# in the user's own cache (a fixed folder in the shared /tmp is one any account can fill)
CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "eva" / "object_views"
# perception.object_classifier's STRETCHES and ViewSettings.poses' default, written out so
# that building the parser imports no numpy or SciPy; tests/test_cli.py checks they agree.
STRETCHES = (0.7, 1.4)
POSES = "likeliest"


def register(cli: Commands) -> None:
    objects = cli.top.add_parser("objects", help="point clouds and the object classifier")
    sub = objects.add_subparsers(dest="objects_command", required=True, metavar="ACTION")

    train = sub.add_parser("train", help="train a model from meshes (one folder per class)")
    add_common(train)
    train.add_argument("mesh_dir", metavar="MESH_DIR")
    train.add_argument("--views", type=whole(1, 1000), default=40, help="rendered views per mesh")
    _add_poses(train)
    _add_stretch(train)
    train.add_argument("--out", metavar="MODEL", help="model file (default: data dir)")
    train.set_defaults(handler=_train)

    classify = sub.add_parser("classify", help="classify the object in front of the sensor")
    add_common(classify)
    classify.add_argument("cloud", metavar="CLOUD")
    classify.add_argument("--model", metavar="M", help="model file (default: trained or built-in)")
    classify.add_argument("--json", action="store_true")
    classify.set_defaults(handler=_classify)

    seg = sub.add_parser("segment", help="table plane and object segments of a cloud")
    add_common(seg)
    seg.add_argument("cloud", metavar="CLOUD")
    seg.add_argument("--json", action="store_true")
    seg.set_defaults(handler=_segment)

    desc = sub.add_parser("esf", help="the 640-value ESF descriptor of a cloud")
    add_common(desc)
    desc.add_argument("cloud", metavar="CLOUD")
    desc.add_argument("--seed", type=whole(0, 2**32 - 1), default=0)
    desc.add_argument("--json", action="store_true")
    desc.set_defaults(handler=_esf)

    ev_seg = cli.eval.add_parser("segmentation", help="object IoU on mOSD-labelled clouds")
    add_common(ev_seg)
    ev_seg.add_argument("--clouds", required=True, metavar="DIR")
    ev_seg.add_argument("--json", metavar="OUT")
    ev_seg.set_defaults(handler=_eval_segmentation)

    ev_obj = cli.eval.add_parser("objects", help="classification accuracy on meshes")
    add_common(ev_obj)
    ev_obj.add_argument("--meshes", metavar="DIR")
    ev_obj.add_argument("--split", choices=("views", "instances"), default="views")
    ev_obj.add_argument("--seeds", type=whole(1, 100), default=1)
    ev_obj.add_argument("--train-meshes", metavar="A")
    ev_obj.add_argument("--test-meshes", metavar="B")
    ev_obj.add_argument("--views", type=whole(1, 1000), default=40, help="rendered views per mesh")
    _add_poses(ev_obj)
    _add_stretch(ev_obj)
    ev_obj.add_argument("--workers", type=whole(1, 64), default=1, help="processes rendering views")
    ev_obj.add_argument(
        "--cache",
        metavar="DIR",
        default=str(CACHE),
        help=f"keep rendered views and their ESF here between runs (default {CACHE}; '' for none)",
    )
    ev_obj.add_argument("--json", metavar="OUT")
    ev_obj.add_argument("--plot", metavar="OUT.png", help="confusion matrix")
    ev_obj.set_defaults(handler=_eval_objects)


def _add_poses(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--poses",
        choices=("likeliest", "sampled"),
        default=POSES,
        help="each mesh rests in its likeliest pose (default: generalises better on the"
        " shared meshes), or each view's pose is drawn by its probability",
    )


def _add_stretch(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--stretch",
        type=float,
        nargs="+",
        default=STRETCHES,
        metavar="F",
        help="also train on copies of each training mesh with its height scaled by each F"
        f" (default {' '.join(map(str, STRETCHES))}; 1 for none); tests use the meshes as they are",
    )


def model_path(args: argparse.Namespace) -> Path:
    from app.object_models import models_dir

    return models_dir(data_dir(args.data_dir)) / "model.skops"


def object_model(args: argparse.Namespace) -> ObjectModel:
    """--model, else the model `eva objects train` saved, else the built-in default."""
    from app.object_models import load_object_model
    from app.progress import TerminalBar

    bar = TerminalBar("training the built-in object model")
    try:
        return load_object_model(getattr(args, "model", None) or "", data_dir(args.data_dir), bar)
    finally:
        bar.finish()


def _train(args: argparse.Namespace) -> int:
    from app.object_models import save_model
    from app.progress import TerminalBar
    from perception.object_classifier import train_model
    from perception.render_views import ViewSettings

    out = Path(args.out) if args.out else model_path(args)
    if out.is_dir():  # said now, not after the whole training
        print(f"eva: {out} is a folder; --out names the model file to write", file=sys.stderr)
        return 2
    skipped: list[str] = []
    bar = TerminalBar("rendering and describing views", unit="mesh")
    try:
        model = train_model(
            args.mesh_dir,
            ViewSettings(views=args.views, poses=args.poses),
            progress=bar,
            stretches=tuple(args.stretch),
            skipped=skipped,
        )
    finally:  # also before the error of a folder with too little left to train on
        bar.finish()
        tell_left_out(skipped, args.mesh_dir)
    save_model(model, out)
    print(f"model of {len(model.classes)} classes ({', '.join(model.classes)}) saved to {out}")
    return 0


def _measured_cloud(path: str):
    """The cloud in `path`, refused by name when not one point in it was measured: classify
    answered "I can't find an object" as if it had looked, segment and ESF named no file."""
    from perception.pointcloud import read_cloud

    cloud = read_cloud(path)
    if not cloud.valid().any():
        raise ValueError(f"{path}: the cloud has no measured points (none, or all NaN)")
    return cloud


def _classify(args: argparse.Namespace) -> int:
    from states.classify_object import classify_cloud

    cloud = _measured_cloud(args.cloud)
    answer = classify_cloud(cloud, object_model(args))
    if args.json:
        print(
            strict_json(
                {
                    "label": answer.label,
                    "probability": answer.probability,
                    "points": answer.points,
                    "reason": answer.reason,
                }
            )
        )
    else:
        print(answer.sentence())
    return 0


def _segment(args: argparse.Namespace) -> int:
    import numpy as np

    from perception.segmentation import object_in_front, segment

    cloud = _measured_cloud(args.cloud)
    result = segment(cloud)
    front = object_in_front(result)
    segments = [
        {"points": len(s), "centroid": list(s.centroid), "extent_m": s.extent_m}
        for s in result.segments
    ]
    front_index = None if front is None else result.segments.index(front)
    if args.json:
        plane = {"normal": list(result.plane.normal), "d": result.plane.d}
        points = int(np.count_nonzero(result.labels == 0))
        print(
            strict_json(
                {"plane": {**plane, "points": points}, "segments": segments, "front": front_index}
            )
        )
    else:
        print(f"plane {result.plane.normal} d={result.plane.d:.3f}; {len(segments)} segments")
        for k, s in enumerate(segments):
            mark = " <- in front" if k == front_index else ""
            print(f"  {k}: {s['points']} points at {np.round(s['centroid'], 3).tolist()}{mark}")
    return 0


def _esf(args: argparse.Namespace) -> int:
    from perception.esf import EsfSettings, esf

    cloud = _measured_cloud(args.cloud).finite()
    warm_up_esf()
    start = time.perf_counter()
    try:
        values = esf(cloud.points, EsfSettings(seed=args.seed))
    except ValueError as err:  # too few distinct points: say of which file
        raise ValueError(f"{args.cloud}: {err}") from err
    ms = (time.perf_counter() - start) * 1000
    if args.json:
        print(strict_json({"esf": values.tolist(), "points": len(cloud), "ms": ms}))
    else:
        print(" ".join(f"{v:.6g}" for v in values))
        print(f"{len(cloud)} points, {ms:.1f} ms", file=sys.stderr)
    return 0


def _eval_segmentation(args: argparse.Namespace) -> int:
    import numpy as np

    from perception.pointcloud import CloudError, read_cloud
    from perception.segmentation import object_iou, segment

    files = sorted(Path(args.clouds).glob("*.pcd"))
    scores, clouds, skipped = [], 0, []
    for path in files:
        try:
            cloud = read_cloud(path)
        except CloudError as error:
            skipped.append(str(error))
            continue
        if cloud.labels is None:
            skipped.append(f"{path}: no 'label' field, nothing to score against")
            continue
        clouds += 1
        scores += object_iou(cloud.labels.astype(np.int64), segment(cloud).labels)
    tell_left_out(skipped, args.clouds)
    if clouds == 0:
        raise ValueError(f"{args.clouds}: no PCD clouds with a 'label' field")
    mean_iou = float(np.mean(scores)) if scores else None  # clouds of a table alone
    result = {"clouds": clouds, "objects": len(scores), "mean_object_iou": mean_iou}
    emit(result, args.json)
    return 0


def _eval_objects(args: argparse.Namespace) -> int:
    if args.meshes and (args.train_meshes or args.test_meshes):
        raise ValueError("give either --meshes or --train-meshes with --test-meshes, not both")
    import numpy as np

    from perception.esf import EsfSettings
    from perception.object_classifier import describe_dataset, mesh_dataset, stretched_copies
    from perception.render_views import ViewSettings

    views = ViewSettings(views=args.views, poses=args.poses)
    settings = EsfSettings()
    stretches = tuple(args.stretch)

    def describe(folder: str, seed: int = 0, augment: bool = True) -> Descriptors:
        from app.progress import TerminalBar

        skipped: list[str] = []
        bar = TerminalBar(f"describing {folder}", unit="mesh")
        try:
            items = mesh_dataset(folder, skipped)
            return describe_dataset(
                items + (stretched_copies(items, stretches) if augment else []),
                replace(views, seed=seed),
                settings,
                cache=args.cache or None,
                workers=args.workers,
                progress=bar,
                skipped=skipped,
            )
        finally:  # also before the error of a folder with no usable mesh
            bar.finish()
            tell_left_out(skipped, folder)

    runs = []
    if args.meshes:
        data = describe(args.meshes)
        for seed in range(args.seeds):
            train, test = split(data, args.split, seed)
            runs.append(score(data, train, data, test, seed))
    elif args.train_meshes and args.test_meshes:
        train_data = describe(args.train_meshes)
        test_data = describe(args.test_meshes, seed=10_000, augment=False)  # other viewpoints
        for seed in range(args.seeds):
            everything = np.ones(len(train_data.X), bool)
            runs.append(
                score(train_data, everything, test_data, np.ones(len(test_data.X), bool), seed)
            )
        data = test_data
    else:
        raise ValueError("give --meshes DIR, or --train-meshes A and --test-meshes B")
    classes = sorted(runs[0][2])
    result = {
        "accuracy": float(np.mean([r[0] for r in runs])),
        "mean_class_accuracy": float(np.mean([r[1] for r in runs])),
        "per_class": {c: float(np.mean([r[2][c] for r in runs])) for c in classes},
        "esf_ms": esf_ms(data, clouds=min(10, args.views)),
        "points_per_view": int(np.mean(data.points[data.original])),
    }
    if len(runs) > 1:
        spread = np.std([r[1] for r in runs])
        print(
            f"mean class accuracy {result['mean_class_accuracy']:.3f} +- {spread:.3f} "
            f"over {len(runs)} seeds",
            file=sys.stderr,
        )
    if args.plot:
        confusion_plot(runs[0][3], classes, args.plot)
    emit(result, args.json)
    return 0


def split(data: Descriptors, how: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Train and test row masks: `views` halves every mesh's views; `instances` puts about a
    third of each class's near-duplicate families (whole meshes) on the test side. Views of
    stretched copies train only (on the side of their family)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    if how == "views":
        test = np.zeros(len(data.X), bool)
        for m in np.unique(data.mesh):
            rows = np.flatnonzero(data.mesh == m)
            test[rng.choice(rows, size=len(rows) // 2, replace=False)] = True
        return ~test, test & data.original
    families, labels = data.families, data.y
    test = np.zeros(len(data.X), bool)
    for label in np.unique(labels):
        names = np.unique(families[labels == label])
        if len(names) < 2:
            continue  # a class with one family cannot be tested on a new instance
        count = max(1, round(len(names) / 3))
        test |= np.isin(families, rng.choice(names, size=count, replace=False))
    return ~test, test & data.original


def score(train: Descriptors, train_rows, test: Descriptors, test_rows, seed: int):
    import numpy as np

    from perception.object_classifier import ObjectClassifier

    model = ObjectClassifier(random_state=seed, n_jobs=1)
    model.fit(train.X[train_rows], train.y[train_rows])
    truth = test.y[test_rows]
    guess = model.predict(test.X[test_rows])
    classes = sorted(set(truth))
    per_class = {c: float(np.mean(guess[truth == c] == c)) for c in classes}
    return (
        float(np.mean(guess == truth)),
        float(np.mean(list(per_class.values()))),
        per_class,
        (truth, guess),
    )


def warm_up_esf() -> None:
    """Load (or, on a new machine, compile) the ESF's code, so timings measure only ESF."""
    import numpy as np

    from perception.esf import EsfSettings, esf

    esf(np.random.default_rng(0).random((100, 3)), EsfSettings(samples=10))


def esf_ms(data: Descriptors, clouds: int = 10) -> float:
    """Mean ESF time on freshly rendered views of the data set's first mesh."""
    from perception.esf import esf
    from perception.meshes import load_mesh, resting_pose
    from perception.render_views import ViewSettings, render_views

    mesh = resting_pose(load_mesh(data.items[0].path))
    views = [c for c in render_views(mesh, ViewSettings(views=clouds)) if len(c) >= 50]
    warm_up_esf()
    start = time.perf_counter()
    for cloud in views:
        esf(cloud.points)
    return (time.perf_counter() - start) * 1000 / max(len(views), 1)


def confusion_plot(pairs, classes: list[str], path: str) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    truth, guess = pairs
    index = {c: k for k, c in enumerate(classes)}
    matrix = np.zeros((len(classes), len(classes)))
    for t, g in zip(truth, guess, strict=True):
        if g in index:
            matrix[index[t], index[g]] += 1
    matrix /= np.maximum(matrix.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1 + 0.6 * len(classes), 1 + 0.6 * len(classes)))
    ax.imshow(matrix, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(classes)), classes, rotation=60, ha="right")
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(len(classes)):
        for j in range(len(classes)):
            if matrix[i, j] >= 0.01:
                ax.text(j, i, f"{matrix[i, j]:.2f}", ha="center", va="center", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cloud_of(frame: DepthFrame) -> Cloud:
    """A depth frame as an organised Cloud."""
    from perception.pointcloud import Cloud

    colors = None if frame.colors is None else frame.colors.reshape(-1, 3)
    return Cloud(frame.points.reshape(-1, 3), colors, width=frame.width, height=frame.height)
