"""`eva eval people`: person detection in depth scored on labelled RGB-D frames.

Each true person is a non-zero label of a frame's NiTE user mask, its box the mask's
bounding box. A detection matches a person when the IoU of its image box with that box is
at least 0.3 (PASCAL-style, as Munaro et al. score), one to one by the Hungarian method
(scipy.optimize.linear_sum_assignment on 1 - IoU). Figures:

- `detected`: matched people; `false_positives`: detections that match no one;
- `mean_mask_iou`: over matched people, the IoU of the detection's own pixels (the points
  of its cluster, on the detector's grid of every stride-th pixel) with the person's mask
  pixels on the same grid: how well the cluster is the person, not only its box;
- `height_error_m`: over matched people with a stated height (`depth_bench.txt`), the mean
  absolute difference of the detected height above the ground and the stated body height.
  The stated heights do not change with pose (crouching frames keep 1.52 m), so a crouching
  person counts with the error of their crouch;
- `ms_per_frame`: the mean time of `detect_people` (cloud to people, HOG included), files
  read beforehand and the first call's set-up left out.

Known mask faults (../shared/data/people_rgbd/SOURCES.md): `depth/inside1`'s mask is empty
although a man's head and shoulders fill the frame. Such a frame can be scored neither for
a miss nor for a false positive, so frames listed in `MASK_FAULTS` are left out and named
on stderr. A frame with an empty mask and not listed (`empty_lab`) is a frame without people.

`--counts FILE` adds organised clouds with only a person count: a CSV with columns
`cloud,people` (paths relative to the CSV); `count_errors` is how many of them got a
different count.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from app.rgbd_frames import FrameError, RgbdFrame, find_calibration, find_frames, read_frame
from geometry import Pinhole
from perception.geometry import Box
from perception.people_depth import PeopleSettings, Person, cloud_from_depth, detect_people
from perception.pointcloud import CloudError

MATCH_IOU = 0.3
# frame prefixes (relative to the set's folder, as their end) whose masks are known wrong
MASK_FAULTS = {
    "depth/inside1": "its NiTE mask is empty but a man's head and shoulders fill the frame"
}


@dataclass
class FrameResult:
    """One scored frame: its true boxes and stated heights, the detections, the matches."""

    name: str
    truth: list[Box]
    stated: list[float | None]
    people: list[Person]
    matches: list[tuple[int, int]]  # (truth index, detection index)
    mask_iou: list[float] = field(default_factory=list)
    ms: float = 0.0


def stated_heights(folder: Path) -> dict[tuple[str, int], float]:
    """(prefix relative to the bench file's folder, user value) -> stated height, from every
    `depth_bench.txt` below `folder` (`PREFIX HEIGHT [USER_VALUE] [SERIAL]`, `//` comments;
    user value 1 when left out, and 1 also names the region of a mask stored as 255).
    Two lines that give one person two heights are an error: either may be the wrong one."""
    heights: dict[tuple[str, int], float] = {}
    stated_at: dict[tuple[str, int], int] = {}
    for bench in sorted(folder.rglob("depth_bench.txt")):
        for number, line in enumerate(bench.read_text(errors="replace").splitlines(), 1):
            words = line.split()
            if not words or line.lstrip().startswith("//"):
                continue
            try:
                height = float(words[1])
                user = int(words[2]) if len(words) > 2 else 1
            except (IndexError, ValueError):
                raise FrameError(
                    f"{bench}, line {number}: expected 'PREFIX HEIGHT [USER_VALUE] [SERIAL]', "
                    f"got {line.strip()[:60]!r}"
                ) from None
            key = (str((bench.parent / words[0]).resolve()), user)
            if key in heights and heights[key] != height:
                raise FrameError(
                    f"{bench}, line {number}: {words[0]} user {user} is {height} m here but "
                    f"{heights[key]} m on line {stated_at[key]}"
                )
            heights[key], stated_at[key] = height, number
    return heights


def true_people(
    frame: RgbdFrame, heights: dict[tuple[str, int], float], stride: int
) -> tuple[list[Box], list[float | None], list[np.ndarray]]:
    """Boxes, stated heights and masks (on the detector's grid) of a frame's people."""
    boxes, stated, masks = [], [], []
    if frame.mask is None:
        return boxes, stated, masks
    labels = [int(v) for v in np.unique(frame.mask) if v > 0]
    for label in labels:
        ys, xs = np.nonzero(frame.mask == label)
        boxes.append(
            Box(float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
        )
        user = 1 if len(labels) == 1 and label == 255 else label
        stated.append(heights.get((str(frame.prefix.resolve()), user)))
        masks.append((frame.mask == label)[::stride, ::stride])
    return boxes, stated, masks


def match(truth: list[Box], found: list[Box]) -> list[tuple[int, int]]:
    """Hungarian one-to-one matching of detections to people at box IoU >= MATCH_IOU."""
    if not truth or not found:
        return []
    from scipy.optimize import linear_sum_assignment

    iou = np.array([[t.iou(f) for f in found] for t in truth])
    rows, cols = linear_sum_assignment(1 - iou)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if iou[r, c] >= MATCH_IOU]


def score_frame(
    frame: RgbdFrame,
    camera: Pinhole,
    heights: dict[tuple[str, int], float],
    settings: PeopleSettings,
    name: str,
    warm_up: bool = False,
) -> FrameResult:
    """One frame scored; `warm_up` runs the detector once untimed first (imports, HOG's
    set-up), so `ms` is the pipeline's cost alone."""
    cloud = cloud_from_depth(frame.depth_m, camera, frame.rgb)
    if warm_up:
        detect_people(cloud, settings=settings)
    start = time.perf_counter()
    scene = detect_people(cloud, settings=settings)
    ms = (time.perf_counter() - start) * 1000
    boxes, stated, masks = true_people(frame, heights, settings.stride)
    people = list(scene.people)
    pairs = match(boxes, [p.box for p in people])
    result = FrameResult(name, boxes, stated, people, pairs, ms=ms)
    s = settings.stride
    for t, d in pairs:
        mine = np.zeros(masks[t].shape, bool)
        index = people[d].indices
        mine[index // cloud.width // s, index % cloud.width // s] = True
        result.mask_iou.append(float((mine & masks[t]).sum() / (mine | masks[t]).sum()))
    return result


def evaluate(
    folder: str | Path,
    camera: Pinhole | None = None,
    settings: PeopleSettings | None = None,
    skipped: list[str] | None = None,
) -> tuple[dict, list[FrameResult]]:
    """The figures of the module's text over the frames below `folder`, and each frame's
    result. Frames that cannot be read or have a known mask fault go to `skipped`."""
    folder = Path(folder)
    settings = settings or PeopleSettings()
    skipped = [] if skipped is None else skipped
    if not folder.is_dir():
        raise FrameError(f"{folder}: no such folder of frames")
    prefixes = find_frames(folder)
    if not prefixes:
        raise FrameError(
            f"{folder}: no frames below it (PREFIX_rgb.png with PREFIX_depth.png and "
            "PREFIX_depth_params.yaml beside it)"
        )
    heights = stated_heights(folder)
    results = []
    for prefix in prefixes:
        name = str(prefix.relative_to(folder))
        fault = next((why for key, why in MASK_FAULTS.items() if name.endswith(key)), None)
        if fault:
            skipped.append(f"{prefix}: {fault} (a known mask fault)")
            continue
        try:
            frame = read_frame(prefix)
            if frame.mask is None:
                raise FrameError(f"{prefix}_user_mask.png: no such file, nothing to score against")
            height, width = frame.depth_m.shape
            cam = (
                replace(camera, width=width, height=height)
                if camera
                else find_calibration(prefix.parent, width, height)
            )
        except (FrameError, ValueError) as error:
            skipped.append(str(error))
            continue
        try:
            results.append(score_frame(frame, cam, heights, settings, name, warm_up=not results))
        except CloudError as error:  # e.g. a depth image with nothing measured
            skipped.append(f"{prefix}: {error}")
    if not results:
        raise FrameError(f"{folder}: none of its {len(prefixes)} frames could be scored")
    ious = [v for r in results for v in r.mask_iou]
    errors = [
        abs(r.people[d].height_m - r.stated[t])
        for r in results
        for t, d in r.matches
        if r.stated[t] is not None
    ]
    summary = {
        "frames": len(results),
        "people": sum(len(r.truth) for r in results),
        "detected": sum(len(r.matches) for r in results),
        "false_positives": sum(len(r.people) - len(r.matches) for r in results),
        "mean_mask_iou": float(np.mean(ious)) if ious else None,
        "height_error_m": float(np.mean(errors)) if errors else None,
        "ms_per_frame": float(np.mean([r.ms for r in results])),
    }
    return summary, results


def read_counts(path: str | Path) -> list[tuple[int, Path, int]]:
    """The counts CSV (`cloud,people`, paths relative to it) as (line, cloud, people), checked
    before any work: FrameError naming the file and line of what is wrong."""
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as file:
            rows = list(csv.reader(file))
    except OSError as error:
        raise FrameError(f"{path}: {error.strerror or error}") from None
    except UnicodeDecodeError:
        raise FrameError(f"{path}: is not UTF-8 text") from None
    except csv.Error as error:
        raise FrameError(f"{path}: {error}") from None
    if not rows or [c.strip() for c in rows[0][:2]] != ["cloud", "people"]:
        raise FrameError(f"{path}: line 1 must be the header 'cloud,people'")
    counts = []
    for number, row in enumerate(rows[1:], 2):
        if not row or not "".join(row).strip():
            continue
        try:
            expected = int(row[1])
            if expected < 0:
                raise ValueError
        except (IndexError, ValueError):
            raise FrameError(
                f"{path}, line {number}: 'people' must be a whole number of 0 or more, "
                f"got {row[1:2] or 'nothing'}"
            ) from None
        counts.append((number, path.parent / row[0].strip(), expected))
    return counts


def count_errors(
    path: str | Path,
    counts: list[tuple[int, Path, int]],
    settings: PeopleSettings | None = None,
    skipped: list[str] | None = None,
) -> int:
    """How many clouds of the counts CSV at `path` (read_counts) get a person count other
    than theirs; a cloud that cannot be read goes to `skipped`."""
    from perception.pointcloud import read_cloud

    skipped = [] if skipped is None else skipped
    wrong = 0
    for number, cloud_path, expected in counts:
        try:
            found = len(detect_people(read_cloud(cloud_path), settings=settings).people)
        except CloudError as error:
            skipped.append(f"{path}, line {number}: {error}")
            continue
        wrong += found != expected
    return wrong


def plot(results: list[FrameResult], path: str | Path) -> None:
    """Per frame: people, detected, false positives; and detected against stated heights."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (bars, heights) = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"width_ratios": [3, 1]})
    x = np.arange(len(results))
    bars.bar(x - 0.27, [len(r.truth) for r in results], 0.27, label="people")
    bars.bar(x, [len(r.matches) for r in results], 0.27, label="detected")
    bars.bar(
        x + 0.27, [len(r.people) - len(r.matches) for r in results], 0.27, label="false positives"
    )
    bars.set_xticks(x, [Path(r.name).name for r in results], rotation=70, fontsize=7)
    bars.legend()
    pairs = [
        (r.stated[t], r.people[d].height_m) for r in results for t, d in r.matches if r.stated[t]
    ]
    if pairs:
        stated, found = np.array(pairs).T
        heights.scatter(stated, found)
        low, high = min(stated.min(), found.min()) - 0.1, max(stated.max(), found.max()) + 0.1
        heights.plot([low, high], [low, high], "k--", lw=0.8)
    heights.set_xlabel("stated height (m)")
    heights.set_ylabel("detected height (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
