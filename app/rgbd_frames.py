"""Registered colour + depth frames on disk in the uc3m vision_utils layout, and their camera.

A frame PREFIX has `PREFIX_rgb.png` (colour), `PREFIX_depth.png` (8-bit depth quantised per
frame: v = 0 no depth, else z = (v - beta) / alpha metres), `PREFIX_depth_params.yaml`
(alpha, beta) and, in a labelled set, `PREFIX_user_mask.png` (0 background, else a person's
label). The intrinsics are a ROS camera_info YAML (`K: [fx, 0, cx, 0, fy, cy, 0, 0, 1]`) in
a calibration folder at or above the frames (`*calib*/**/*.yaml`). See
../shared/data/people_rgbd/SOURCES.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geometry import Pinhole
from hardware.image_files import MAX_IMAGE_PIXELS, read_image

SUFFIXES = ("_rgb.png", "_depth.png", "_depth_params.yaml", "_user_mask.png")


class FrameError(ValueError):
    """A frame or calibration file that cannot be used; the message names it and why."""


@dataclass(frozen=True, eq=False)
class RgbdFrame:
    """One frame: RGB (H x W x 3 uint8), depth in metres (0 where unmeasured), the person
    labels (None when the frame has no mask file)."""

    prefix: Path
    rgb: np.ndarray
    depth_m: np.ndarray
    mask: np.ndarray | None


def frame_prefix(path: str | Path) -> Path:
    """The PREFIX of a frame given as PREFIX or as one of its files."""
    path = Path(path)
    for suffix in SUFFIXES:
        if path.name.endswith(suffix):
            return path.with_name(path.name[: -len(suffix)])
    return path


def read_frame(path: str | Path, max_pixels: int = MAX_IMAGE_PIXELS) -> RgbdFrame:
    """The frame of PREFIX (or of one of its files); FrameError naming the missing or bad file."""
    import cv2

    prefix = frame_prefix(path)
    files = {s: prefix.with_name(prefix.name + s) for s in SUFFIXES}
    for suffix in SUFFIXES[:3]:
        if not files[suffix].is_file():
            raise FrameError(
                f"{files[suffix]}: no such file (a frame PREFIX needs PREFIX_rgb.png, "
                "PREFIX_depth.png and PREFIX_depth_params.yaml)"
            )
    rgb = cv2.cvtColor(
        read_image(files["_rgb.png"], cv2.IMREAD_COLOR, max_pixels), cv2.COLOR_BGR2RGB
    )
    raw = read_image(files["_depth.png"], cv2.IMREAD_UNCHANGED, max_pixels)
    if raw.ndim != 2 or raw.dtype != np.uint8:
        raise FrameError(
            f"{files['_depth.png']}: not an 8-bit one-channel depth image "
            f"({raw.dtype}, {raw.shape[2] if raw.ndim == 3 else 1} channels)"
        )
    alpha, beta = depth_params(files["_depth_params.yaml"])
    depth = np.where(raw > 0, (raw.astype(np.float32) - beta) / alpha, 0.0).astype(np.float32)
    if raw.shape != rgb.shape[:2]:
        raise FrameError(
            f"{files['_depth.png']}: {raw.shape[1]}x{raw.shape[0]} pixels but its colour "
            f"image is {rgb.shape[1]}x{rgb.shape[0]}: they must be registered"
        )
    mask = None
    if files["_user_mask.png"].is_file():
        mask = read_image(files["_user_mask.png"], cv2.IMREAD_GRAYSCALE, max_pixels)
        if mask.shape != raw.shape:
            raise FrameError(
                f"{files['_user_mask.png']}: {mask.shape[1]}x{mask.shape[0]} pixels, "
                f"its depth image {raw.shape[1]}x{raw.shape[0]}"
            )
    return RgbdFrame(prefix, rgb, depth, mask)


_NUMBER = r"([-+0-9.eE]+)"


def depth_params(path: Path) -> tuple[float, float]:
    """alpha and beta of an OpenCV FileStorage YAML (`alpha: 8.28e+01`, `beta: -80.2`)."""
    text = path.read_text(errors="replace")
    values = []
    for key in ("alpha", "beta"):
        found = re.search(rf"^\s*{key}\s*:\s*{_NUMBER}\s*$", text, re.MULTILINE)
        try:
            values.append(float(found[1]) if found else None)
        except ValueError:
            values.append(None)
        if values[-1] is None or not np.isfinite(values[-1]):
            raise FrameError(f"{path}: no number for {key!r} (expected a line '{key}: <number>')")
    if values[0] <= 0:
        raise FrameError(f"{path}: alpha {values[0]:g} must be > 0 (metres = (v - beta) / alpha)")
    return values[0], values[1]


def find_calibration(start: Path, width: int, height: int) -> Pinhole:
    """The camera of the first camera_info YAML (`K:`) of a `*calib*` folder at or above
    `start` whose size is width x height; FrameError saying where it looked else."""
    start = start.resolve()
    looked = []
    for folder in (start, *start.parents):
        for calib in sorted(p for p in folder.glob("*calib*") if p.is_dir()):
            for path in sorted(calib.rglob("*.yaml")):
                looked.append(path)
                camera = camera_info(path)
                if camera is not None and (camera.width, camera.height) == (width, height):
                    return camera
        if folder.parent == folder or len(looked) > 100:
            break
    where = (
        f"none of {len(looked)} calibration files is for"
        if looked
        else "no calibration folder (*calib*) holds intrinsics for"
    )
    raise FrameError(
        f"{start}: {where} a {width}x{height} camera at or above it; give --fx --fy --cx --cy"
    )


def camera_info(path: Path) -> Pinhole | None:
    """The camera of a ROS camera_info YAML, or None when it has no K, width and height."""
    text = path.read_text(errors="replace")
    k = re.search(r"^K:\s*\[([^\]]*)\]", text, re.MULTILINE)
    w = re.search(r"^width:\s*(\d+)", text, re.MULTILINE)
    h = re.search(r"^height:\s*(\d+)", text, re.MULTILINE)
    if not (k and w and h):
        return None
    try:
        values = [float(x) for x in k[1].split(",")]
    except ValueError:
        return None
    if len(values) != 9 or values[0] <= 0 or values[4] <= 0:
        return None
    return Pinhole(int(w[1]), int(h[1]), values[0], values[4], values[2], values[5])


def find_frames(folder: str | Path) -> list[Path]:
    """The PREFIX of every frame below `folder` (its `_rgb.png` with depth and params beside)."""
    prefixes = []
    for rgb in sorted(Path(folder).rglob("*_rgb.png")):
        prefix = frame_prefix(rgb)
        if all(prefix.with_name(prefix.name + s).is_file() for s in SUFFIXES[1:3]):
            prefixes.append(prefix)
    return prefixes
