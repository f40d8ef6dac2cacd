"""The gated Kalman tracker bridged by a colour-histogram particle filter (Munaro et al.).

Each particle is a box (centre and width; the aspect ratio is the detected
face's). It is weighted by how much the HSV histogram inside it resembles the
face's reference histogram, compared with the Bhattacharyya coefficient; the
weighted mean box measures the face on frames without a detection. Colour
survives what defeats a face detector and optical flow alike: the person
turning round, blur, a change of pose. The reference is learned from
detected boxes only, so the filter never learns the background it drifted to.
200 particles, as in the OpenMP/ROS face-tracking paper.
"""

from __future__ import annotations

import cv2
import numpy as np

from perception.geometry import Box
from perception.tracker import BoxTracker

# HSV bins: hue, saturation, value. Value matters for dark hair seen from behind.
BINS = (8, 8, 4)
RANGES = [0, 180, 0, 256, 0, 256]


def histogram(hsv: np.ndarray, box: Box) -> np.ndarray | None:
    """Normalised HSV histogram inside box, or None when the box lies off the image."""
    h, w = hsv.shape[:2]
    x1, y1 = max(int(box.x1), 0), max(int(box.y1), 0)
    x2, y2 = min(int(box.x2), w), min(int(box.y2), h)
    if x2 - x1 < 2 or y2 - y1 < 2:
        return None
    hist = cv2.calcHist([hsv[y1:y2, x1:x2]], [0, 1, 2], None, BINS, RANGES)
    return cv2.normalize(hist, hist, 1.0, 0.0, cv2.NORM_L1)


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> float:
    """Bhattacharyya coefficient of two normalised histograms: 1 identical, 0 disjoint."""
    return float(np.sum(np.sqrt(p * q)))


class ParticleTracker(BoxTracker):
    """BoxTracker whose gaps between detections are measured by a colour particle filter."""

    def __init__(
        self,
        *args,
        particles: int = 200,
        position_sigma: float = 0.08,
        scale_sigma: float = 0.03,
        sharpness: float = 20.0,
        min_similarity: float = 0.6,
        learning_rate: float = 0.1,
        seed: int = 0,
        **kwargs,
    ):
        """Sigmas are per frame, as fractions of the box width; `sharpness` is lambda in
        the weight exp(-lambda (1 - BC)); below `min_similarity` the filter reports nothing."""
        super().__init__(*args, **kwargs)
        self.particles = particles
        self.position_sigma = position_sigma
        self.scale_sigma = scale_sigma
        self.sharpness = sharpness
        self.min_similarity = min_similarity
        self.learning_rate = learning_rate
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._reference: np.ndarray | None = None
        self._states: np.ndarray | None = None  # particles x (cx, cy, width)
        self._aspect = 1.0
        self.similarity_ = 0.0

    def reset(self) -> None:
        super().reset()
        self._reference, self._states = None, None

    def _learn(self, image: np.ndarray | None, box: Box) -> None:
        if image is None:
            return
        hist = histogram(cv2.cvtColor(image, cv2.COLOR_BGR2HSV), box)
        if hist is None:
            return
        if self._reference is None:
            self._reference = hist
        else:
            a = self.learning_rate
            self._reference = (1 - a) * self._reference + a * hist
        self._aspect = box.height / max(box.width, 1.0)
        cx, cy = box.center
        self._states = np.tile([cx, cy, box.width], (self.particles, 1)).astype(float)

    def _bridge(self, image: np.ndarray, predicted: Box) -> Box | None:
        if self._reference is None or self._states is None:
            return None
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        states = self._diffuse(self._states, predicted)
        weights = np.array([self._likelihood(hsv, self._box_of(s)) for s in states])
        if weights.sum() <= 0:
            return None
        weights /= weights.sum()
        mean = weights @ states
        self._states = states[self._resample(weights)]
        box = self._box_of(mean)
        hist = histogram(hsv, box)
        self.similarity_ = bhattacharyya(hist, self._reference) if hist is not None else 0.0
        return box if self.similarity_ >= self.min_similarity else None

    def _diffuse(self, states: np.ndarray, predicted: Box) -> np.ndarray:
        """Move the particles with the filter's predicted motion plus random-walk noise."""
        cx, cy = predicted.center
        mean = states.mean(axis=0)
        drift = np.array([cx - mean[0], cy - mean[1], 0.0])
        width = max(predicted.width, 1.0)
        noise = self._rng.normal(0.0, 1.0, states.shape) * [
            self.position_sigma * width,
            self.position_sigma * width * self._aspect,
            self.scale_sigma * width,
        ]
        moved = states + drift + noise
        moved[:, 2] = np.maximum(moved[:, 2], 4.0)
        return moved

    def _likelihood(self, hsv: np.ndarray, box: Box) -> float:
        hist = histogram(hsv, box)
        if hist is None:
            return 0.0
        return float(np.exp(-self.sharpness * (1.0 - bhattacharyya(hist, self._reference))))

    def _resample(self, weights: np.ndarray) -> np.ndarray:
        """Systematic resampling: indices of the particles that survive, by weight."""
        n = len(weights)
        positions = (self._rng.random() + np.arange(n)) / n
        return np.minimum(np.searchsorted(np.cumsum(weights), positions), n - 1)

    def _box_of(self, state: np.ndarray) -> Box:
        cx, cy, w = state
        h = w * self._aspect
        return Box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
