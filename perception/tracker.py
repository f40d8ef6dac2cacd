"""One followed face: the gated Kalman filter, which detection belongs to it, and when it is lost.

The filter predicts on every frame (thesis 4.3). A detection corrects it only
when its innovation is plausible: its squared Mahalanobis distance lies within
a chi-square bound. That is what the thesis's filter lacked when a persistent
false positive dragged it away. A detection outside the gate can still take
over a track that has lost its face, but only once the spatio-temporal filter
(Starke et al., alg. III.2) has confirmed it as a face of its own.

Gating on position alone lets any face that passes close by pull the track
away, and a false detection that persists long enough take it over. So a
detection must also look like the track's face before it may correct it or
take it over: its width must be within `scale_tolerance` of the width last
detected (a face does not grow by a third between two detections, but another
person passing nearer the camera does), and its colour histogram must resemble
the track's gallery (a few HSV histograms of the face's past detected views)
by at least `match_similarity` in Bhattacharyya coefficient (a false detection
on the background does not).

Subclasses (lk_tracker, particle_tracker) add an appearance model that measures
the box on frames where no detection matched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from perception.geometry import Box, Detection
from perception.kalman import THESIS_Q, THESIS_R, BoxKalman

# Degrees of freedom of a box measurement: two corners.
MEASUREMENT_DOF = 4
# HSV bins: hue, saturation, value. Value matters for dark hair seen from behind.
BINS = (8, 8, 4)
RANGES = [0, 180, 0, 256, 0, 256]


def chi2_gate(probability: float) -> float:
    """The squared-Mahalanobis bound a true detection stays within with this probability:
    the chi-square quantile for 4 degrees of freedom. Its survival function is
    exp(-x/2) (1 + x/2), inverted here by bisection (scipy.stats would cost every start
    half a second of imports)."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"gate probability must lie in (0, 1), got {probability}")
    assert MEASUREMENT_DOF == 4  # the closed form below is the one of 4 degrees of freedom
    low, high = 0.0, 1.0
    while math.exp(-high / 2) * (1 + high / 2) > 1.0 - probability:
        high *= 2.0
    for _ in range(200):
        middle = (low + high) / 2
        if math.exp(-middle / 2) * (1 + middle / 2) > 1.0 - probability:
            low = middle
        else:
            high = middle
        if high - low <= 1e-12 * high:
            break
    return (low + high) / 2


def clipped(shape: tuple[int, ...], box: Box) -> tuple[int, int, int, int] | None:
    """Integer (x1, y1, x2, y2) of box inside an image of this shape; None when off it."""
    h, w = shape[:2]
    x1, y1 = max(int(box.x1), 0), max(int(box.y1), 0)
    x2, y2 = min(int(box.x2), w), min(int(box.y2), h)
    if x2 - x1 < 2 or y2 - y1 < 2:
        return None
    return x1, y1, x2, y2


def head_region(box: Box, hair_margin: float) -> Box:
    """The face box extended up by `hair_margin` of its height: hair still shows when the
    person turns away, the face does not."""
    return Box(box.x1, box.y1 - hair_margin * box.height, box.x2, box.y2)


def counts(hsv: np.ndarray, box: Box) -> np.ndarray | None:
    """HSV histogram (pixel counts) inside box, or None when the box lies off the image."""
    inside = clipped(hsv.shape, box)
    if inside is None:
        return None
    x1, y1, x2, y2 = inside
    return cv2.calcHist([hsv[y1:y2, x1:x2]], [0, 1, 2], None, BINS, RANGES)


def normalised(hist: np.ndarray) -> np.ndarray:
    total = float(hist.sum())
    return hist / total if total > 0 else hist


def histogram(hsv: np.ndarray, box: Box) -> np.ndarray | None:
    """Normalised HSV histogram inside box, or None when the box lies off the image."""
    hist = counts(hsv, box)
    return normalised(hist) if hist is not None else None


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> float:
    """Bhattacharyya coefficient of two normalised histograms: 1 identical, 0 disjoint."""
    return float(np.sum(np.sqrt(p * q)))


class ColourGallery:
    """The colour appearance of one face: HSV histograms of a few of its detected views.

    A view is added only when it differs from every kept one (Bhattacharyya
    coefficient below `novelty`), so the gallery spans the face's poses and
    lighting rather than repeating the latest frame; the oldest view but the
    first goes when it is full. A box resembles the face by its best match.
    """

    def __init__(self, size: int = 8, novelty: float = 0.95, hair_margin: float = 0.3):
        """`hair_margin`: the region compared is the box extended up by this fraction of
        its height (head_region)."""
        self.size = size
        self.novelty = novelty
        self.hair_margin = hair_margin
        self.views_: list[np.ndarray] = []

    def clear(self) -> None:
        self.views_ = []

    def describe(self, image: np.ndarray, box: Box) -> np.ndarray | None:
        """Normalised HSV histogram of the face region of box in a BGR image (None: off it)."""
        inside = clipped(image.shape, head_region(box, self.hair_margin))
        if inside is None:
            return None
        x1, y1, x2, y2 = inside
        hsv = cv2.cvtColor(image[y1:y2, x1:x2], cv2.COLOR_BGR2HSV)
        return normalised(cv2.calcHist([hsv], [0, 1, 2], None, BINS, RANGES))

    def add(self, image: np.ndarray, box: Box) -> None:
        hist = self.describe(image, box)
        if hist is None or self._best(hist) >= self.novelty:
            return
        if len(self.views_) >= self.size:
            del self.views_[1]
        self.views_.append(hist)

    def similarity(self, image: np.ndarray, box: Box) -> float | None:
        """Best Bhattacharyya coefficient of box against the kept views (None: nothing kept)."""
        hist = self.describe(image, box) if self.views_ else None
        return self._best(hist) if hist is not None else None

    def _best(self, hist: np.ndarray) -> float:
        return max((bhattacharyya(hist, view) for view in self.views_), default=0.0)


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
    # False once the box is more guess than measurement: the filter has only extrapolated
    # for longer than the tracker's `report_coast_s`, or the appearance model alone has
    # carried it for longer than `trust_bridge_s`. The track goes on (so the detector
    # finds the face again around it), but a report of where the face is withholds it.
    reliable: bool = True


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
        scale_tolerance: float = 0.3,
        match_similarity: float = 0.65,
        report_coast_s: float = 0.25,
        trust_bridge_s: float = 2.0,
    ):
        """`max_missing_s`: lost after this long without any measurement.
        `reacquire_after_s`: a confirmed face outside the gate may take the track over
        once the track has gone this long without a detection of its own.
        `scale_tolerance`, `match_similarity`: how far a detection's width may differ from
        the last detected width (as a fraction), and how much its colour must resemble
        the track's gallery, for it to correct or take over the track (0 disables the
        colour check). `report_coast_s`, `trust_bridge_s`: the track is `reliable` for
        this long after its last measurement, and after its last detection."""
        if scale_tolerance <= 0:
            raise ValueError(f"scale_tolerance must be positive, got {scale_tolerance}")
        self.q = q
        self.r = r
        self.max_missing_s = max_missing_s
        self.gate_probability = gate_probability
        self.reacquire_after_s = reacquire_after_s
        self.bridge_r_scale = bridge_r_scale
        self.scale_tolerance = scale_tolerance
        self.match_similarity = match_similarity
        self.report_coast_s = report_coast_s
        self.trust_bridge_s = trust_bridge_s
        self._gate = chi2_gate(gate_probability)
        self._confirmer = FaceConfirmer()
        self._gallery = ColourGallery()
        self._width = 0.0  # of the last detected box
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
        self._gallery.clear()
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

    def resembles(self, box: Box, image: np.ndarray | None = None) -> bool:
        """Whether a detected box looks like this track's face: its size, and its colour."""
        ratio = box.width / max(self._width, 1.0)
        if not 1.0 / (1.0 + self.scale_tolerance) <= ratio <= 1.0 + self.scale_tolerance:
            return False
        if image is None or self.match_similarity <= 0:
            return True
        similarity = self._gallery.similarity(image, box)
        return similarity is None or similarity >= self.match_similarity

    def accepts(self, box: Box, image: np.ndarray | None = None) -> bool:
        """Whether a detected box may correct this track: inside the gate and resembling it."""
        return self.in_gate(box) and self.resembles(box, image)

    def start(self, t: float, box: Box, image: np.ndarray | None = None) -> Track:
        """Begin (or restart) the track on a detected box."""
        self._kalman.initialize(box)
        self._t, self._last_seen, self._last_measured, self._hits = t, t, t, 1
        self._gallery.clear()
        self._seen(image, box)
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
        match = self._match(detections, image)
        # The track has lost its face and a confirmed face that looks like it is elsewhere:
        # take it over. A face that does not look like it must wait until the track is lost.
        takers = [d for d in confirmed if self.resembles(d.box, image)]
        if match is None and t - self._last_seen >= self.reacquire_after_s and takers:
            return self.start(t, max(takers, key=lambda d: d.box.area).box, image)
        return self.update(t, match, image, predicted)

    def update(
        self, t: float, match: Detection | None, image: np.ndarray | None, predicted: Box
    ) -> Track | None:
        """After predict(t): correct by the assigned detection, else by appearance, else coast."""
        if match is not None:
            self._kalman.correct(match.box)
            self._last_seen = self._last_measured = t
            self._hits += 1
            self._seen(image, match.box)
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

    def _match(self, detections: list[Detection], image: np.ndarray | None) -> Detection | None:
        """The detection nearest the prediction in Mahalanobis distance that it accepts."""
        accepted = [det for det in detections if self.accepts(det.box, image)]
        return min(accepted, key=lambda det: self.distance2(det.box), default=None)

    def _seen(self, image: np.ndarray | None, box: Box) -> None:
        """A detection confirmed the face at box: remember its size and appearance."""
        self._width = box.width
        if image is not None:
            self._gallery.add(image, box)
        self._learn(image, self._kalman.box)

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
            reliable=t - self._last_measured <= self.report_coast_s
            and t - self._last_seen <= self.trust_bridge_s,
        )
