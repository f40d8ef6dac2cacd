"""The gated Kalman tracker bridged by pyramidal Lucas-Kanade optical flow (thesis 4.1).

Between detections, corner points inside the last box are followed from the
previous frame to this one; their median motion and spread give the new box,
which corrects the filter as a less exact measurement. Points that do not
come back to where they started (forward-backward check) are dropped, which
is what keeps the flow from sliding off onto the background.
"""

from __future__ import annotations

import cv2
import numpy as np

from perception.geometry import Box
from perception.tracker import BoxTracker


def to_gray(image: np.ndarray) -> np.ndarray:
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


class LKTracker(BoxTracker):
    """BoxTracker whose gaps between detections are measured by sparse optical flow."""

    def __init__(
        self,
        *args,
        max_points: int = 60,
        min_points: int = 6,
        fb_error_px: float = 1.0,
        window: int = 15,
        levels: int = 3,
        **kwargs,
    ):
        super().__init__(*args, **kwargs)
        self.max_points = max_points
        self.min_points = min_points
        self.fb_error_px = fb_error_px
        self.window = window
        self.levels = levels
        self._gray: np.ndarray | None = None
        self._box: Box | None = None

    def reset(self) -> None:
        super().reset()
        self._gray, self._box = None, None

    def _learn(self, image: np.ndarray | None, box: Box) -> None:
        if image is not None:
            self._gray, self._box = to_gray(image), box

    def _bridge(self, image: np.ndarray, predicted: Box) -> Box | None:
        gray = to_gray(image)
        previous, box = self._gray, self._box
        self._gray = gray
        if previous is None or box is None or previous.shape != gray.shape:
            return None
        moved = self._flow(previous, gray, box)
        if moved is not None and image.ndim == 3 and not self.resembles(moved, image):
            moved = None  # the points slid off the face onto something that does not look like it
        self._box = moved
        return moved

    def _flow(self, previous: np.ndarray, gray: np.ndarray, box: Box) -> Box | None:
        points = self._features(previous, box)
        if points is None:
            return None
        params = dict(winSize=(self.window, self.window), maxLevel=self.levels)
        forward, ok1, _ = cv2.calcOpticalFlowPyrLK(previous, gray, points, None, **params)
        back, ok2, _ = cv2.calcOpticalFlowPyrLK(gray, previous, forward, None, **params)
        fb = np.linalg.norm((back - points).reshape(-1, 2), axis=1)
        good = (ok1.ravel() == 1) & (ok2.ravel() == 1) & (fb <= self.fb_error_px)
        if good.sum() < self.min_points:
            return None
        p0, p1 = points.reshape(-1, 2)[good], forward.reshape(-1, 2)[good]
        dx, dy = np.median(p1 - p0, axis=0)
        # Scale from the change of pairwise distances, robust to a few bad points.
        d0 = np.linalg.norm(p0[:, None] - p0[None], axis=2)
        d1 = np.linalg.norm(p1[:, None] - p1[None], axis=2)
        pairs = d0 > 1.0
        scale = float(np.median(d1[pairs] / d0[pairs])) if pairs.any() else 1.0
        return box.shifted(float(dx), float(dy)).scaled(scale)

    def _features(self, gray: np.ndarray, box: Box) -> np.ndarray | None:
        h, w = gray.shape
        x1, y1 = max(int(box.x1), 0), max(int(box.y1), 0)
        x2, y2 = min(int(box.x2), w), min(int(box.y2), h)
        if x2 - x1 < 4 or y2 - y1 < 4:
            return None
        mask = np.zeros_like(gray)
        mask[y1:y2, x1:x2] = 255
        min_distance = max(2, int(min(x2 - x1, y2 - y1) / 10))
        points = cv2.goodFeaturesToTrack(
            gray, self.max_points, qualityLevel=0.01, minDistance=min_distance, mask=mask
        )
        if points is None or len(points) < self.min_points:
            return None
        return points.astype(np.float32)
