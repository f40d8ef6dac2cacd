"""`eva people-detect CLOUD_OR_FRAME`, `eva eval people`, `eva bench people`: people in depth."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli import Commands, add_common, tell_left_out
from app.cli_args import decimal, whole

if TYPE_CHECKING:
    from geometry import Pinhole
    from perception.people_depth import PeopleScene

TARGET_MS = 33.0  # issue 13: the depth pipeline at 30 Hz on this 2-core machine, p95
SHARED_FRAMES = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "people_rgbd"


def register(cli: Commands) -> None:
    detect = cli.top.add_parser(
        "people-detect", help="people in an organised RGB-D cloud or a colour + depth frame"
    )
    add_common(detect)
    detect.add_argument(
        "source",
        metavar="CLOUD_OR_FRAME",
        help="an organised .pcd/.ply cloud, or a frame PREFIX (or its PREFIX_rgb.png) with "
        "PREFIX_depth.png and PREFIX_depth_params.yaml beside it",
    )
    _add_intrinsics(detect)
    detect.add_argument("--json", action="store_true")
    detect.set_defaults(handler=_detect)

    evaluate = cli.eval.add_parser("people", help="people in depth on frames with person masks")
    add_common(evaluate)
    evaluate.add_argument("--frames", required=True, metavar="DIR", help="the set's folder")
    evaluate.add_argument("--counts", metavar="FILE", help="CSV cloud,people of organised clouds")
    _add_intrinsics(evaluate)
    evaluate.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    evaluate.add_argument("--plot", metavar="OUT.png", help="per-frame counts and heights")
    evaluate.set_defaults(handler=_eval)

    bench = cli.bench.add_parser("people", help="the depth people pipeline on 640x480 clouds")
    add_common(bench)
    bench.add_argument("--frames", type=whole(10, 100_000), default=300, help="frames timed")
    bench.add_argument(
        "--data",
        metavar="DIR",
        help="time real frames found below DIR (default: the shared people_rgbd set if "
        "present, else a rendered room with two people)",
    )
    bench.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    bench.set_defaults(handler=_bench)


def _add_intrinsics(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "intrinsics", "for depth frames, instead of the set's calibration folder (all four)"
    )
    for name in ("fx", "fy"):
        group.add_argument(f"--{name}", type=decimal(1.0, 100_000.0), metavar="PX")
    for name in ("cx", "cy"):
        group.add_argument(f"--{name}", type=decimal(-100_000.0, 100_000.0), metavar="PX")


def given_camera(args: argparse.Namespace, width: int, height: int) -> Pinhole | None:
    """The camera of --fx --fy --cx --cy, None when none is given; all four or none."""
    from geometry import Pinhole

    values = [args.fx, args.fy, args.cx, args.cy]
    if all(v is None for v in values):
        return None
    if any(v is None for v in values):
        missing = [
            f"--{n}" for n, v in zip(("fx", "fy", "cx", "cy"), values, strict=True) if v is None
        ]
        raise ValueError(f"intrinsics need all of --fx --fy --cx --cy; missing {' '.join(missing)}")
    return Pinhole(width, height, *values)


def _scene(args: argparse.Namespace) -> PeopleScene:
    from app.rgbd_frames import find_calibration, read_frame
    from perception.people_depth import cloud_from_depth, detect_people
    from perception.pointcloud import read_cloud

    source = Path(args.source)
    if source.suffix.lower() in (".pcd", ".ply"):
        try:
            return detect_people(read_cloud(source))
        except ValueError as error:
            message = str(error)
            raise ValueError(
                message if message.startswith(str(source)) else f"{source}: {message}"
            ) from None
    frame = read_frame(source)
    height, width = frame.depth_m.shape
    camera = given_camera(args, width, height) or find_calibration(
        frame.prefix.parent, width, height
    )
    try:
        return detect_people(cloud_from_depth(frame.depth_m, camera, frame.rgb))
    except ValueError as error:
        raise ValueError(f"{frame.prefix}: {error}") from None


def _detect(args: argparse.Namespace) -> int:
    scene = _scene(args)
    people = [person_json(p) for p in scene.people]
    ground = {
        "normal": list(scene.ground.plane.normal),
        "sensor_height_m": scene.ground.plane.d,
        "fitted": scene.ground.fitted,
    }
    if args.json:
        from app.json_out import strict_json

        print(strict_json({"ground": ground, "people": people}))
        return 0
    how = "fitted" if scene.ground.fitted else "assumed (no floor in view)"
    print(f"ground {how}: sensor {scene.ground.plane.d:.2f} m above it; {len(people)} people")
    for k, p in enumerate(people):
        x, y, z = p["ground_point"]
        box = p["head_box"]
        print(
            f"  {k}: at x {x:+.2f} z {z:.2f} m, {p['height_m']:.2f} m tall, head box "
            f"{box[0]:.0f},{box[1]:.0f}-{box[2]:.0f},{box[3]:.0f}, confidence {p['confidence']:.2f}"
        )
    return 0


def person_json(person) -> dict:
    def box(b) -> list[float]:
        return [b.x1, b.y1, b.x2, b.y2]

    return {
        "ground_point": list(person.ground_point),
        "centroid": list(person.centroid),
        "height_m": person.height_m,
        "box": box(person.box),
        "head_centre": list(person.head_centre),
        "head_box": box(person.head_box),
        "confidence": person.confidence,
        "hog_score": person.hog_score,
    }


def _eval(args: argparse.Namespace) -> int:
    from app.json_out import emit
    from app.people_eval import count_errors, evaluate, plot, read_counts

    counts = read_counts(args.counts) if args.counts else None  # a bad file: before any work
    skipped: list[str] = []
    camera = given_camera(args, 0, 0)  # each frame's own size replaces 0 x 0
    try:
        summary, results = evaluate(args.frames, camera, skipped=skipped)
    finally:
        tell_left_out(skipped, args.frames)
    if counts is not None:
        left: list[str] = []
        try:
            summary["count_errors"] = count_errors(args.counts, counts, skipped=left)
        finally:
            tell_left_out(left, args.counts)
    if args.plot:
        plot(results, args.plot)
    emit(summary, args.json)
    return 0


def _bench(args: argparse.Namespace) -> int:
    import numpy as np

    from perception.people_depth import detect_people

    clouds, what = _bench_clouds(args.data)
    detect_people(clouds[0])  # imports and HOG's first call are not the pipeline's cost
    ms = []
    for k in range(args.frames):
        cloud = clouds[k % len(clouds)]
        start = time.perf_counter()
        detect_people(cloud)
        ms.append((time.perf_counter() - start) * 1000)
    p50, p95 = (float(np.percentile(ms, q)) for q in (50, 95))
    figures = {
        "clouds": what,
        "frames": len(ms),
        "p50_ms": p50,
        "p95_ms": p95,
        "target_ms": TARGET_MS,
    }
    print(
        f"people in depth, 640x480, {what}: p50 {p50:.1f} ms ({p50 / TARGET_MS:.2f} x target), "
        f"p95 {p95:.1f} ms ({p95 / TARGET_MS:.2f} x target {TARGET_MS:g} ms; below 1 meets it)"
    )
    if args.json:
        from app.json_out import strict_json

        Path(args.json).write_text(strict_json(figures, indent=2) + "\n")
    return 0


def _bench_clouds(data: str | None) -> tuple[list, str]:
    """The clouds to time: real 640x480 frames below `data` (or the shared set), else a
    rendered room."""
    from app.rgbd_frames import find_calibration, find_frames, read_frame
    from perception.people_depth import cloud_from_depth

    folder = Path(data) if data else SHARED_FRAMES
    if data and not folder.is_dir():
        raise ValueError(f"{folder}: no such folder of frames")
    prefixes = find_frames(folder) if folder.is_dir() else []
    if data and not prefixes:
        raise ValueError(
            f"{folder}: no frames below it (PREFIX_rgb.png, _depth.png, _depth_params.yaml)"
        )
    clouds = []
    for prefix in prefixes:
        frame = read_frame(prefix)
        if frame.depth_m.shape != (480, 640):
            continue
        clouds.append(
            cloud_from_depth(frame.depth_m, find_calibration(prefix.parent, 640, 480), frame.rgb)
        )
    if clouds:
        return clouds, f"{len(clouds)} real frames of {folder.resolve()}"
    if data:
        raise ValueError(f"{folder}: none of its frames is 640x480")
    from perception.people_scenes import Figure, Room, render

    room = Room((Figure(-0.6, 2.5, 1.8), Figure(0.7, 3.2, 1.6)))
    print("no real frames found: timing a rendered room with two people", file=sys.stderr)
    return [render(room, colors=True, seed=s) for s in range(3)], "a rendered room"
