"""One followed face: the gated Kalman filter, which detection belongs to it, and when it is lost.

The filter predicts on every frame (thesis 4.3). A detection corrects it only
when its innovation is plausible: its squared Mahalanobis distance lies within
a chi-square bound. That is what the thesis's filter lacked when a persistent
false positive dragged it away. A detection outside the gate can still take
over a track that has lost its face, but only once the spatio-temporal filter
(Starke et al., alg. III.2) has confirmed it as a face of its own.

Subclasses (lk_tracker, particle_tracker) add an appearance model that measures
the box on frames where no detection matched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from perception.geometry import Box, Detection
from perception.kalman import THESIS_Q, THESIS_R, BoxKalman

# Degrees of freedom of a box measurement: two corners.
MEASUREMENT_DOF = 4


def chi2_gate(probability: float) -> float:
    """The squared-Mahalanobis bound a true detection stays within with this probability."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"gate probability must lie in (0, 1), got {probability}")
    return float(chi2.ppf(probability, MEASUREMENT_DOF))


@dataclass(frozen=True)
class Track:
    """The filter's estimate of one face at time t."""

    box: Box
    velocity: tuple[float, float]  # of the box centre, px/s
    t: float
    last_seen: float  # time of the last detection that corrected it
    hits: int  # detections folded in so far
    detected: bool  # this frame's estimate was corrected by a detection
    track_id: int = 0
    bridged: bool = False  # corrected by the appearance model instead of a detection


class FaceConfirmer:
    """Minimal spatio-temporal confirmation of detections (Starke et al., alg. III.2).

    A candidate matches a kept face when the intersection covers at least
    `overlap` of the kept box and the area ratio lies within 1 +- `size_tol`;
    a match raises its count k (up to k_max), a miss lowers it and a face below
    k_min that misses is dropped. A face counts as true while k >= k_min.
    """

    def __init__(self, overlap: float = 0.5, size_tol: float = 0.2, k_min: int = 3, k_max: int = 6):
        self.overlap = overlap
        self.size_tol = size_tol
        self.k_min = k_min
        self.k_max = k_max
        self._faces: list[tuple[Box, int]] = []

    def reset(self) -> None:
        self._faces = []

    def update(self, detections: list[Detection]) -> list[Detection]:
        """Fold in one frame's detections; returns those that belong to a confirmed face."""
        kept: list[tuple[Box, int]] = []
        confirmed: list[Detection] = []
        unmatched = list(detections)
        for box, k in self._faces:
            match = next((d for d in unmatched if self._matches(d.box, box)), None)
            if match is None:
                if k >= self.k_min:
                    kept.append((box, k - 1))
                continue
            unmatched.remove(match)
            k = min(k + 1, self.k_max)
            kept.append((match.box, k))
            if k >= self.k_min:
                confirmed.append(match)
        kept.extend((d.box, 1) for d in unmatched)
        self._faces = kept
        return confirmed

    def _matches(self, candidate: Box, face: Box) -> bool:
        if face.area <= 0:
            return False
        covers = candidate.intersection(face) / face.area >= self.overlap
        return covers and abs(candidate.area / face.area - 1.0) <= self.size_tol


class BoxTracker:
    """Follows one face box through detections that may be missing or false for a while."""

    def __init__(
        self,
        q: float | tuple[float, float] = THESIS_Q,
        r: float = THESIS_R,
        max_missing_s: float = 0.7,
        gate_probability: float = 0.999,
        reacquire_after_s: float = 0.2,
        bridge_r_scale: float = 4.0,
    ):
        """`max_missing_s`: lost after this long without any measurement.
        `reacquire_after_s`: a confirmed face outside the gate may take the track over
        once the track has gone this long without a detection of its own."""
        self.q = q
        self.r = r
        self.max_missing_s = max_missing_s
        self.gate_probability = gate_probability
        self.reacquire_after_s = reacquire_after_s
        self.bridge_r_scale = bridge_r_scale
        self._gate = chi2_gate(gate_probability)
        self._confirmer = FaceConfirmer()
        self._kalman = BoxKalman(q=q, r=r)
        self._t: float | None = None
        self._last_seen = 0.0
        self._last_measured = 0.0
        self._hits = 0

    @property
    def active(self) -> bool:
        return self._kalman.initialized

    def reset(self) -> None:
        self._kalman = BoxKalman(q=self.q, r=self.r)
        self._confirmer.reset()
        self._t = None
        self._hits = 0

    def shift(self, dx: float, dy: float) -> None:
        """Compensate the image motion caused by the head turning since the last frame."""
        if self.active:
            self._kalman.shift(dx, dy)

    def search_region(self, grow: float = 2.2) -> Box | None:
        """Where to look for the face in the next frame: around the prediction."""
        return self._kalman.box.scaled(grow) if self.active else None

    def predict(self, t: float) -> Box:
        """Advance the filter to time t (every frame) and return the predicted box."""
        box = self._kalman.predict(max(t - self._t, 0.0))
        self._t = t
        return box

    def distance2(self, box: Box) -> float:
        """Squared Mahalanobis distance of a box from the current prediction."""
        return self._kalman.mahalanobis2(box)

    def in_gate(self, box: Box) -> bool:
        return self.distance2(box) <= self._gate

    def start(self, t: float, box: Box, image: np.ndarray | None = None) -> Track:
        """Begin (or restart) the track on a detected box."""
        self._kalman.initialize(box)
        self._t, self._last_seen, self._last_measured, self._hits = t, t, t, 1
        self._learn(image, box)
        return self._track(t, detected=True)

    def step(
        self, t: float, detections: list[Detection], image: np.ndarray | None = None
    ) -> Track | None:
        """Predict to time t, fold in the detection that passes the gate; None once lost.

        `image` (BGR) feeds the appearance model of subclasses; the plain Kalman
        tracker ignores it.
        """
        confirmed = self._confirmer.update(detections)
        if not self.active:
            if not detections:
                return None
            return self.start(t, max(detections, key=lambda d: d.box.area).box, image)
        predicted = self.predict(t)
        match = self._match(detections)
        if match is None and t - self._last_seen >= self.reacquire_after_s and confirmed:
            # The track has lost its face and a confirmed face is elsewhere: take it over.
            return self.start(t, max(confirmed, key=lambda d: d.box.area).box, image)
        return self.update(t, match, image, predicted)

    def update(
        self, t: float, match: Detection | None, image: np.ndarray | None, predicted: Box
    ) -> Track | None:
        """After predict(t): correct by the assigned detection, else by appearance, else coast."""
        if match is not None:
            self._kalman.correct(match.box)
            self._last_seen = self._last_measured = t
            self._hits += 1
            self._learn(image, self._kalman.box)
            return self._track(t, detected=True)
        bridged = self._bridge(image, predicted) if image is not None else None
        if bridged is not None and self.in_gate(bridged):
            self._kalman.correct(bridged, self.bridge_r_scale)
            self._last_measured = t
            return self._track(t, detected=False, bridged=True)
        if t - self._last_measured > self.max_missing_s:
            self.reset()
            return None
        return self._track(t, detected=False)

    def _match(self, detections: list[Detection]) -> Detection | None:
        """The detection nearest the prediction in Mahalanobis distance, if within the gate."""
        best, best_d = None, self._gate
        for det in detections:
            d = self.distance2(det.box)
            if d <= best_d:
                best, best_d = det, d
        return best

    def _learn(self, image: np.ndarray | None, box: Box) -> None:
        """Hook: the appearance model sees the face at a box a detection confirmed."""

    def _bridge(self, image: np.ndarray, predicted: Box) -> Box | None:
        """Hook: the box measured from appearance on a frame without a matching detection."""
        return None

    def _track(self, t: float, detected: bool, bridged: bool = False) -> Track:
        return Track(
            box=self._kalman.box,
            velocity=self._kalman.velocity,
            t=t,
            last_seen=self._last_seen,
            hits=self._hits,
            detected=detected,
            bridged=bridged,
        )
