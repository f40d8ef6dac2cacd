"""Draws what Eva saw and decided onto a frame: detections green, Kalman estimate red (as
in the thesis's figures), the object looked at (a scan's looks thin, the answer filled in
amber with its label), the state and the last command."""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from perception.geometry import Box
from states.follow_face import FollowStep

log = logging.getLogger(__name__)

GREEN = (0, 200, 0)
RED = (0, 0, 255)
WHITE = (255, 255, 255)
AMBER = (0, 190, 255)
GREY = (200, 200, 200)


@dataclass(frozen=True)
class Sighting:
    """An object as this frame shows it: its outline in pixels and what it was taken for.
    `final` is the answer Eva gives; a scan's other looks are not final."""

    outline: np.ndarray  # N x 2 pixel positions (x, y)
    label: str
    final: bool


def annotate(
    image: np.ndarray,
    state: str,
    last_command: str,
    t: float,
    step: FollowStep | None,
    sighting: Sighting | None = None,
) -> np.ndarray:
    """A copy of `image` with the overlay; `step` is the follow result for this frame,
    `sighting` the object looked at last."""
    out = image.copy()
    if sighting is not None:
        _sighting(out, sighting)
    if step is not None:
        for det in step.detections:
            _box(out, det.box, GREEN, 2)
        if step.track is not None:
            _box(out, step.track.box, RED, 2)
            cx, cy = (int(round(c)) for c in step.track.box.center)
            cv2.drawMarker(out, (cx, cy), RED, cv2.MARKER_CROSS, 12, 2)
        elif step.body is not None:  # follow.depth: the person's head, their face away
            _box(out, step.body, AMBER, 2)
            x, y = int(round(step.body.x1)), int(round(step.body.y1))
            _text(out, "person", (max(x, 5), max(y - 8, 70)))
        if step.scanning:
            _text(out, "searching", (10, out.shape[0] - 12))
    h, w = out.shape[:2]
    cv2.drawMarker(out, (w // 2, h // 2), WHITE, cv2.MARKER_TILTED_CROSS, 10, 1)
    _text(out, f"t={t:6.2f}s  state: {state}", (10, 22))
    if last_command:
        _text(out, f'heard: "{last_command}"', (10, 46))
    return out


def _sighting(image: np.ndarray, sighting: Sighting) -> None:
    outline = np.round(sighting.outline).astype(np.int32).reshape(-1, 1, 2)
    if len(outline) < 3:
        return
    colour = AMBER if sighting.final else GREY
    if sighting.final:  # the answer: the object tinted, so it stands out of the table
        tint = image.copy()
        cv2.fillPoly(tint, [outline], colour)
        cv2.addWeighted(tint, 0.35, image, 0.65, 0, dst=image)
    cv2.polylines(image, [outline], True, colour, 2 if sighting.final else 1, cv2.LINE_AA)
    x, y = outline[:, 0, 0].min(), outline[:, 0, 1].min()
    h, w = image.shape[:2]
    _text(image, sighting.label, (int(np.clip(x, 5, w - 150)), int(np.clip(y - 8, 70, h - 30))))


def _box(image: np.ndarray, box: Box, colour: tuple[int, int, int], thickness: int) -> None:
    p1 = (int(round(box.x1)), int(round(box.y1)))
    p2 = (int(round(box.x2)), int(round(box.y2)))
    cv2.rectangle(image, p1, p2, colour, thickness)


def _text(image: np.ndarray, text: str, origin: tuple[int, int]) -> None:
    """White text in a dark outline, readable on any background. The outline is the same
    thin text shifted by a pixel each way: drawn thicker, OpenCV 5 also widens the glyphs,
    and the outline drifted off the letters ("fcollow_facee")."""
    x, y = origin
    # Hershey fonts have ASCII only; a lone surrogate crashed the process inside putText.
    text = text.encode("ascii", "replace").decode("ascii")
    for dx, dy in ((-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)):
        cv2.putText(
            image, text, (x + dx, y + dy), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA
        )
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.6, WHITE, 1, cv2.LINE_AA)


class VideoSink:
    """Writes annotated frames to an .mp4 (or .avi) file; the format is chosen by suffix.

    The frames go to a `.part` file beside it, put in the file's place at `close`: a
    session that never got to a frame (Ctrl-C at start, a device missing) leaves the
    video of an earlier run as it was, not an empty file in its place."""

    def __init__(self, path: str, fps: float, size: tuple[int, int]):
        fourcc = cv2.VideoWriter_fourcc(*("MJPG" if path.lower().endswith(".avi") else "mp4v"))
        self.path = path
        target = Path(path)
        if target.is_dir():  # found now, not after the whole session, at the move
            raise OSError(f"cannot write video {path}: it is a folder; name the file")
        self._part = target.with_name(f"{target.stem}.part{target.suffix}")
        self._writer = cv2.VideoWriter(str(self._part), fourcc, fps, size)
        if not self._writer.isOpened():
            raise OSError(f"cannot write video {path} (try a .mp4 or .avi name)")
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        self._writer.write(image)
        self.frames += 1

    def close(self) -> None:
        self._writer.release()
        if self.frames:
            os.replace(self._part, self.path)
            return
        self._part.unlink(missing_ok=True)
        log.warning("no frame was filmed: %s not written", self.path)
