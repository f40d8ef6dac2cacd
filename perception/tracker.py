"""One followed face: the Kalman filter plus which detection belongs to it and when it is lost.

The filter predicts on every frame and is corrected only by a detection close
to its prediction, so a face elsewhere in the image never pulls the estimate
across the picture in one step (thesis 4.3; gating proper comes with issue 4).
"""

from __future__ import annotations

from dataclasses import dataclass

from perception.geometry import Box, Detection
from perception.kalman import THESIS_Q, THESIS_R, BoxKalman


@dataclass(frozen=True)
class Track:
    """The filter's estimate of the followed face at time t."""

    box: Box
    velocity: tuple[float, float]  # of the box centre, px/s
    t: float
    last_seen: float  # time of the last detection that corrected it
    hits: int  # detections folded in so far
    detected: bool  # this frame's estimate was corrected by a detection


class BoxTracker:
    """Follows one face box through detections that may be missing for a while."""

    def __init__(
        self,
        q: float | tuple[float, float] = THESIS_Q,
        r: float = THESIS_R,
        max_missing_s: float = 0.7,
        gate: float = 1.0,
    ):
        self.q = q
        self.r = r
        self.max_missing_s = max_missing_s
        self.gate = gate
        self._kalman = BoxKalman(q=q, r=r)
        self._t: float | None = None
        self._last_seen = 0.0
        self._hits = 0

    @property
    def active(self) -> bool:
        return self._kalman.initialized

    def reset(self) -> None:
        self._kalman = BoxKalman(q=self.q, r=self.r)
        self._t = None
        self._hits = 0

    def shift(self, dx: float, dy: float) -> None:
        """Compensate the image motion caused by the head turning since the last frame."""
        if self.active:
            self._kalman.shift(dx, dy)

    def search_region(self, grow: float = 2.2) -> Box | None:
        """Where to look for the face in the next frame: around the prediction."""
        return self._kalman.box.scaled(grow) if self.active else None

    def step(self, t: float, detections: list[Detection]) -> Track | None:
        """Predict to time t, fold in the matching detection if any; None once lost."""
        if not self.active:
            if not detections:
                return None
            first = max(detections, key=lambda d: d.box.area)
            self._kalman.initialize(first.box)
            self._t, self._last_seen, self._hits = t, t, 1
            return self._track(t, detected=True)
        predicted = self._kalman.predict(max(t - self._t, 0.0))
        self._t = t
        match = self._match(predicted, detections)
        if match is not None:
            self._kalman.correct(match.box)
            self._last_seen = t
            self._hits += 1
            return self._track(t, detected=True)
        if t - self._last_seen > self.max_missing_s:
            self.reset()
            return None
        return self._track(t, detected=False)

    def _match(self, predicted: Box, detections: list[Detection]) -> Detection | None:
        """The detection nearest the prediction, if its centre lies within `gate` box widths."""
        px, py = predicted.center
        limit = self.gate * max(predicted.width, predicted.height)
        best, best_d = None, limit
        for det in detections:
            cx, cy = det.box.center
            d = ((cx - px) ** 2 + (cy - py) ** 2) ** 0.5
            if d <= best_d:
                best, best_d = det, d
        return best

    def _track(self, t: float, detected: bool) -> Track:
        return Track(
            box=self._kalman.box,
            velocity=self._kalman.velocity,
            t=t,
            last_seen=self._last_seen,
            hits=self._hits,
            detected=detected,
        )
