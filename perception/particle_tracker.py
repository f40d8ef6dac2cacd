"""The gated Kalman tracker bridged by a colour-histogram particle filter (Munaro et al.).

Each particle is a box (centre and width; the aspect ratio is the detected
face's, the width stays between the last detected width and `scale_tolerance`
more, because a turned head is no smaller than its face). It is weighted by
how much the HSV histogram inside it resembles the face's reference histogram,
compared with the Bhattacharyya coefficient; the weighted mean box measures
the face on frames without a detection. Colour survives what defeats a face
detector and optical flow alike: the person turning round, blur, a change of
pose. The reference is learned from detected boxes only, so the filter never
learns the background it drifted to. 200 particles, as in the OpenMP/ROS
face-tracking paper.
"""

from __future__ import annotations

import cv2
import numpy as np

from perception.geometry import Box
from perception.tracker import (
    BoxTracker,
    bhattacharyya,
    counts,
    head_region,
    histogram,
    normalised,
)


class ParticleTracker(BoxTracker):
    """BoxTracker whose gaps between detections are measured by a colour particle filter."""

    def __init__(
        self,
        *args,
        bridge_r_scale: float = 1.0,
        particles: int = 200,
        position_sigma: float = 0.08,
        scale_sigma: float = 0.03,
        sharpness: float = 20.0,
        min_similarity: float = 0.5,
        learning_rate: float = 0.1,
        seed: int = 0,
        hair_margin: float = 0.3,
        ring_grow: float = 1.6,
        ring_weight: float = 0.5,
        **kwargs,
    ):
        """Sigmas are per frame, as fractions of the box width; `sharpness` is lambda in
        the weight exp(-lambda (1 - BC)); below `min_similarity` the filter reports nothing.
        `hair_margin`: the colour model covers the face box extended up by this fraction of
        its height, because hair still shows when the person turns away. `ring_weight`:
        how much resemblance of the ring around the box (grown `ring_grow` times) to the
        face lowers a particle's score, so boxes centre on the head, not inside it."""
        super().__init__(*args, bridge_r_scale=bridge_r_scale, **kwargs)
        self.particles = particles
        self.position_sigma = position_sigma
        self.scale_sigma = scale_sigma
        self.sharpness = sharpness
        self.min_similarity = min_similarity
        self.learning_rate = learning_rate
        self.seed = seed
        self.hair_margin = hair_margin
        self.ring_grow = ring_grow
        self.ring_weight = ring_weight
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
        hist = histogram(cv2.cvtColor(image, cv2.COLOR_BGR2HSV), self._model_region(box))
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
        hist = histogram(hsv, self._model_region(box))
        self.similarity_ = bhattacharyya(hist, self._reference) if hist is not None else 0.0
        return box if self.similarity_ >= self.min_similarity else None

    def _diffuse(self, states: np.ndarray, predicted: Box) -> np.ndarray:
        """Random-walk the particles, scaled to the face's size.

        No drift by the filter's velocity: when the detector loses a face it is
        usually turning, not moving on, and extrapolating carried the cloud off it.
        """
        width = max(predicted.width, 1.0)
        noise = self._rng.normal(0.0, 1.0, states.shape) * [
            self.position_sigma * width,
            self.position_sigma * width * self._aspect,
            self.scale_sigma * width,
        ]
        moved = states + noise
        # A face keeps its size while undetected; left free, the width random-walks until
        # the box covers the head and its surroundings alike. Not below the detected
        # width: a box inside the head matches its colours as well as one around it.
        grow = 1.0 + self.scale_tolerance
        moved[:, 2] = np.clip(moved[:, 2], max(self._width, 4.0), self._width * grow)
        return moved

    def _model_region(self, box: Box) -> Box:
        return head_region(box, self.hair_margin)

    def _likelihood(self, hsv: np.ndarray, box: Box) -> float:
        """exp(-lambda (1 - score)), score = BC(box) - ring_weight BC(ring around the box).

        A box inside a large patch of the face's colours matches as well as one on the
        head; the ring term prefers the one whose surroundings differ.
        """
        region = self._model_region(box)
        inner = counts(hsv, region)
        if inner is None:
            return 0.0
        score = bhattacharyya(normalised(inner), self._reference)
        if self.ring_weight:
            ring = np.maximum(counts(hsv, region.scaled(self.ring_grow)) - inner, 0.0)
            score -= self.ring_weight * bhattacharyya(normalised(ring), self._reference)
        return float(np.exp(-self.sharpness * (1.0 - score)))

    def _resample(self, weights: np.ndarray) -> np.ndarray:
        """Systematic resampling: indices of the particles that survive, by weight."""
        n = len(weights)
        positions = (self._rng.random() + np.arange(n)) / n
        return np.minimum(np.searchsorted(np.cumsum(weights), positions), n - 1)

    def _box_of(self, state: np.ndarray) -> Box:
        cx, cy, w = state
        h = w * self._aspect
        return Box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
