"""Evaluation of face following on OTB-style sequences (img/*.jpg + groundtruth_rect.txt).

Eva is not given the first box: it detects on its own every frame, as on the
robot, and reports its followed box or none. Metrics as Munaro et al.: a box
with PASCAL overlap >= 0.3 with the ground truth is a hit; success_rate =
hits / frames with ground truth; fppf = reported boxes that hit nothing / frames.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hardware.image_files import ImageFileError, read_image
from perception.face_detector import FaceDetector
from perception.geometry import Box
from perception.multi_tracker import TRACKERS, make_tracker

HIT_OVERLAP = 0.3
# OTB sequences are recorded at about 30 Hz; the file has no time stamps.
SEQUENCE_FPS = 30.0
# Small frames are scanned enlarged so the cascade's 24 px window fits a face.
MIN_SCAN_WIDTH = 256
# The follow loop's Kalman tuning (states.follow_face.FollowSettings): the thesis's
# Q = 0.01 I grows so sure of constant velocity that its gate shuts out a moving face.
TRACKER_SETTINGS = {"q": (4.0, 2500.0), "r": 42.25}


class SequenceError(ValueError):
    """A sequence folder that cannot be evaluated; names the file and what is wrong."""


@dataclass(frozen=True)
class Sequence:
    """Frame files in order and the ground-truth box of each (None where the box is absent)."""

    folder: Path
    frames: tuple[Path, ...]
    truth: tuple[Box | None, ...]


@dataclass(frozen=True)
class FrameResult:
    """What the tracker reported on one frame, with the raw detections."""

    box: Box | None
    detections: tuple[Box, ...]


@dataclass(frozen=True)
class TrackerScore:
    success_rate: float
    fppf: float
    center_error_px: float
    ms_per_frame: float

    def as_dict(self) -> dict[str, float | None]:
        """The figures for JSON: a centre error of no tracked frame at all is null."""
        error = self.center_error_px
        return {
            "success_rate": round(self.success_rate, 4),
            "fppf": round(self.fppf, 4),
            "center_error_px": None if np.isnan(error) else round(error, 2),
            "ms_per_frame": round(self.ms_per_frame, 2),
        }


def load_sequence(folder: str | Path) -> Sequence:
    """Read an OTB folder; raises SequenceError naming the file and line that is wrong."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SequenceError(f"sequence {folder}: no such folder")
    frames = tuple(sorted((folder / "img").glob("*.jpg")))
    if not frames:
        raise SequenceError(f"sequence {folder}: no frames in {folder / 'img'} (img/*.jpg)")
    gt_file = folder / "groundtruth_rect.txt"
    if not gt_file.is_file():
        raise SequenceError(f"sequence {folder}: ground truth {gt_file} is missing")
    truth: list[Box | None] = []
    # a byte that is no UTF-8 shows in the line quoted below, not as a codec error
    text = gt_file.read_text(encoding="utf-8", errors="replace")
    for number, line in enumerate(text.splitlines(), start=1):
        fields = [f for f in re.split(r"[,\s]+", line.strip()) if f]
        try:
            x, y, w, h = (float(f) for f in fields)
        except ValueError:
            raise SequenceError(
                f"{gt_file} line {number}: expected 'x,y,w,h' (4 numbers), got {line!r}"
            ) from None
        # OTB marks frames without the target by a zero or negative size.
        truth.append(Box.from_xywh(x, y, w, h) if w > 0 and h > 0 else None)
    if len(truth) != len(frames):
        raise SequenceError(
            f"{gt_file}: {len(truth)} ground-truth lines for {len(frames)} frames in img/"
        )
    return Sequence(folder, frames, tuple(truth))


def read_frame(path: Path) -> np.ndarray:
    try:
        return read_image(path, cv2.IMREAD_COLOR)
    except ImageFileError as err:
        raise SequenceError(f"frame {err}") from None


def detector_for(width: int, min_neighbors: int = 5) -> FaceDetector:
    """A detector that scans frames narrower than MIN_SCAN_WIDTH enlarged."""
    scale = max(1.0, MIN_SCAN_WIDTH / width)
    return FaceDetector(min_size=16, min_neighbors=min_neighbors, full_frame_scale=scale)


def run_tracker(
    sequence: Sequence, kind: str | None, detector: FaceDetector | None = None
) -> tuple[list[FrameResult], float]:
    """Follow the sequence with tracker `kind` (None: raw detections only, the baseline).

    Returns per-frame results and the mean milliseconds per frame.
    """
    first = read_frame(sequence.frames[0])
    detector = detector or detector_for(first.shape[1])
    tracker = make_tracker(kind, **TRACKER_SETTINGS) if kind is not None else None
    results: list[FrameResult] = []
    elapsed = 0.0
    for index, path in enumerate(sequence.frames):
        image = read_frame(path)
        start = time.perf_counter()
        detections = detector.detect(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        if tracker is None:
            best = max(detections, key=lambda d: d.box.area) if detections else None
            box = best.box if best is not None else None
        else:
            track = tracker.step(index / SEQUENCE_FPS, detections, image)
            # An unreliable box (extrapolated, or carried by appearance alone for long)
            # is withheld: reporting a guess that drifted off the face is a false positive.
            box = track.box if track is not None and track.reliable else None
        elapsed += time.perf_counter() - start
        results.append(FrameResult(box, tuple(d.box for d in detections)))
    return results, 1000.0 * elapsed / len(sequence.frames)


def score(sequence: Sequence, results: list[FrameResult], ms_per_frame: float) -> TrackerScore:
    hits = false = 0
    errors = []
    with_truth = sum(t is not None for t in sequence.truth)
    for truth, result in zip(sequence.truth, results, strict=True):
        if result.box is None:
            continue
        if truth is not None and result.box.iou(truth) >= HIT_OVERLAP:
            hits += 1
        else:
            false += 1
        if truth is not None:
            (ax, ay), (bx, by) = result.box.center, truth.center
            errors.append(((ax - bx) ** 2 + (ay - by) ** 2) ** 0.5)
    return TrackerScore(
        success_rate=hits / with_truth if with_truth else 0.0,
        fppf=false / len(results),
        center_error_px=float(np.mean(errors)) if errors else float("nan"),
        ms_per_frame=ms_per_frame,
    )


def evaluate(
    folder: str | Path,
    kinds: list[str],
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[Sequence, dict[str, TrackerScore], dict[str, list[FrameResult]]]:
    """Scores (and per-frame results) of each tracker kind on the sequence in folder;
    `progress(done, kinds, kind)` before each tracker runs."""
    for kind in kinds:
        if kind not in TRACKERS:
            raise ValueError(f"tracker {kind!r} is unknown (known: {', '.join(TRACKERS)})")
    sequence = load_sequence(folder)
    scores, runs = {}, {}
    for k, kind in enumerate(kinds):
        if progress is not None:
            progress(k, len(kinds), kind)
        results, ms = run_tracker(sequence, kind)
        scores[kind], runs[kind] = score(sequence, results, ms), results
    return sequence, scores, runs


def plot(sequence: Sequence, runs: dict[str, list[FrameResult]], out: str | Path) -> None:
    """x and y of the box centre over time: detections, tracker outputs, ground truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    first = next(iter(runs.values()))
    for axis, coord in zip(axes, (0, 1), strict=True):
        det_x = [i for i, r in enumerate(first) for _ in r.detections]
        det_v = [b.center[coord] for r in first for b in r.detections]
        axis.plot(det_x, det_v, "k.", markersize=3, label="detections")
        for kind, results in runs.items():
            values = [r.box.center[coord] if r.box else np.nan for r in results]
            axis.plot(values, label=kind)
        gt = [t.center[coord] if t else np.nan for t in sequence.truth]
        axis.plot(gt, "g--", label="ground truth")
        axis.set_ylabel("x (px)" if coord == 0 else "y (px)")
    axes[0].legend(loc="best", fontsize="small")
    axes[1].set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(str(out))
    plt.close(fig)
