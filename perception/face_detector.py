"""Viola-Jones face detection with OpenCV's Haar cascades, over the whole frame or regions.

A full 640x480 scan is the slow step of following (60-90 ms here), so callers
scan the whole frame at reduced scale and search small regions around known
faces at full resolution (`rois`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from perception.geometry import Box, Detection

CASCADES = {
    "default": "haarcascade_frontalface_default.xml",
    "alt2": "haarcascade_frontalface_alt2.xml",
}


def cascade_path(name: str) -> Path:
    """The file of a cascade named in CASCADES, or a path to a cascade XML of one's own."""
    if name in CASCADES:
        return Path(cv2.data.haarcascades) / CASCADES[name]
    return Path(name)


class FaceDetector:
    """Frontal faces in a grey image; configuration only in __init__, the cascade loads lazily."""

    def __init__(
        self,
        cascade: str = "default",
        scale_factor: float = 1.1,
        min_neighbors: int = 5,
        min_size: int = 24,
        full_frame_scale: float = 0.5,
    ):
        self.cascade = cascade
        self.scale_factor = scale_factor
        self.min_neighbors = min_neighbors
        self.min_size = min_size
        self.full_frame_scale = full_frame_scale
        self._classifier: cv2.CascadeClassifier | None = None

    def load(self) -> None:
        """Load the cascade now; raises ValueError naming the file when it is missing or bad."""
        path = cascade_path(self.cascade)
        if not path.is_file():
            known = ", ".join(sorted(CASCADES))
            raise ValueError(f"face cascade {self.cascade!r}: no file {path} (known: {known})")
        try:
            classifier = cv2.CascadeClassifier(str(path))
        except (cv2.error, SystemError):  # a file that is no XML: OpenCV's parser threw
            classifier = None
        if classifier is None or classifier.empty():
            raise ValueError(f"face cascade {self.cascade!r}: {path} is not a cascade file")
        self._classifier = classifier

    def detect(self, gray: np.ndarray, rois: list[Box] | None = None) -> list[Detection]:
        """Faces in `gray`: in the given regions at full scale, else the whole reduced frame."""
        if gray.ndim != 2 or gray.dtype != np.uint8 or gray.size == 0:
            raise ValueError(f"face detector needs a non-empty uint8 grey image, got {gray.shape}")
        if self._classifier is None:
            self.load()
        if rois is None:
            return self._detect_scaled(gray, self.full_frame_scale)
        found: list[Detection] = []
        for roi in rois:
            found.extend(self._detect_in(gray, roi))
        return _merge(found)

    def _detect_scaled(self, gray: np.ndarray, scale: float) -> list[Detection]:
        small = gray
        if scale != 1.0:
            small = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        min_side = max(int(round(self.min_size * scale)), 20)
        return [
            Detection(Box(x1 / scale, y1 / scale, x2 / scale, y2 / scale), n)
            for (x1, y1, x2, y2), n in self._run(small, min_side, None)
        ]

    def _detect_in(self, gray: np.ndarray, roi: Box) -> list[Detection]:
        h, w = gray.shape
        x1, y1 = max(int(roi.x1), 0), max(int(roi.y1), 0)
        x2, y2 = min(int(np.ceil(roi.x2)), w), min(int(np.ceil(roi.y2)), h)
        if x2 - x1 < self.min_size or y2 - y1 < self.min_size:
            return []
        # A region is searched for a face about a third to a whole of its size: the
        # region was grown around the expected face, so smaller windows are wasted work.
        side = min(x2 - x1, y2 - y1)
        min_side = max(self.min_size, side // 4)
        found = self._run(gray[y1:y2, x1:x2], min_side, side)
        return [Detection(Box(a + x1, b + y1, c + x1, d + y1), n) for (a, b, c, d), n in found]

    def _run(self, image: np.ndarray, min_side: int, max_side: int | None):
        kwargs = {}
        if max_side is not None:
            kwargs["maxSize"] = (max_side, max_side)
        boxes, neighbors = self._classifier.detectMultiScale2(
            image,
            scaleFactor=self.scale_factor,
            minNeighbors=self.min_neighbors,
            minSize=(min_side, min_side),
            **kwargs,
        )
        return [
            ((float(x), float(y), float(x + bw), float(y + bh)), int(n))
            for (x, y, bw, bh), n in zip(boxes, neighbors, strict=True)
        ]


def _merge(detections: list[Detection], iou: float = 0.5) -> list[Detection]:
    """Drop duplicates found by overlapping regions, keeping the better-supported box."""
    kept: list[Detection] = []
    for det in sorted(detections, key=lambda d: -d.neighbors):
        if all(det.box.iou(k.box) < iou for k in kept):
            kept.append(det)
    return kept
