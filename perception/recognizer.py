"""Who a face crop belongs to: Eigenfaces, Fisherfaces or LBPH (OpenCV's cv2.face), open set.

scikit-learn conventions: configuration in __init__, `fit(X, y)` learns, `predict(X)`
never does. X is a sequence of equal-sized uint8 grey crops, y their names. Besides
the enrolled names, predictions can be UNKNOWN (a face, but nobody enrolled: its
distance to every enrolled face exceeds `threshold_`, learned from the enrolled
data) and NO_FACE (the crop holds no face by the frontal cascade).

Choices measured on AT&T (benchmarks/bench_faces.py): comparing with every crop and
its mirror image; Eigenfaces on slightly blurred crops; Fisherfaces compared by
cosine distance in their subspace (OpenCV's Euclidean nearest neighbour is worse
there). LBPH is computed here rather than by cv2.face (radius 2, 8x8
cells, Hellinger distance): OpenCV yields LBP histograms only from train() and
compares a query with each training crop in a loop, which made enrollment and
prediction too slow; vectorised, a batch of crops is a few whole-array operations
and a query one matrix product.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from threadpoolctl import ThreadpoolController

log = logging.getLogger(__name__)

METHODS = ("eigen", "fisher", "lbph")
UNKNOWN = "Unknown"
NO_FACE = "No face"
THRESHOLD_QUERIES = 200
NEIGHBOURS = 8  # LBP samples per pixel


@dataclass(frozen=True)
class Identity:
    """The answer for one crop: a name, UNKNOWN or NO_FACE, and the distance it rests on."""

    name: str
    distance: float

    @property
    def known(self) -> bool:
        return self.name not in (UNKNOWN, NO_FACE)


class FaceRecognizer:
    """Nearest-neighbour face identification with an open-set threshold."""

    def __init__(
        self,
        method: str = "lbph",
        unknown_threshold: float | None = None,
        threshold_far: float = 0.02,
        mirror: bool = True,
        check_face: bool = False,
    ):
        self.method = method
        self.unknown_threshold = unknown_threshold
        self.threshold_far = threshold_far
        self.mirror = mirror
        self.check_face = check_face

    # -- learning -----------------------------------------------------------------------

    def fit(self, X: Sequence[np.ndarray], y: Sequence[str]) -> FaceRecognizer:
        if self.method not in METHODS:
            raise ValueError(f"face method {self.method!r}: use one of {', '.join(METHODS)}")
        images = _as_batch(X)
        names = np.asarray(list(y), dtype=object)
        if len(images) != len(names) or len(images) == 0:
            raise ValueError(
                f"fit needs one name per crop and at least one crop, "
                f"got {len(images)} crops and {len(names)} names"
            )
        self.classes_ = np.array(sorted(set(names)), dtype=object)
        labels = np.searchsorted(self.classes_, names)
        self.method_ = self.method
        if self.method == "fisher" and len(self.classes_) < 2:
            # Fisherfaces separate classes; with one person there is nothing to separate.
            log.warning("Fisherfaces need two people; using Eigenfaces while only one is enrolled")
            self.method_ = "eigen"
        group = np.arange(len(images))
        # Mirror images double the training data, but make OpenCV's LDA collapse (AT&T: 0.41).
        # LBPH compares the query's mirror image instead: the same distances, half the gallery.
        if self.mirror and self.method_ == "eigen":
            images = np.concatenate([images, images[:, :, ::-1]])
            labels, group = np.concatenate([labels, labels]), np.concatenate([group, group])
        self.labels_ = labels
        self.shape_ = images.shape[1:]
        if self.method_ == "lbph":
            self.model_ = LBPHistograms()
            self.mirror_columns_ = self.model_.mirror_columns() if self.mirror else None
            self.features_ = self.model_.transform(images)
        else:
            self.model_ = _create(self.method_)
            self.model_.train(list(self._prepare(images)), labels.astype(np.int32))
            self.mean_ = self.model_.getMean().reshape(1, -1)
            self.components_ = self.model_.getEigenVectors()
            self.features_ = self._features(images)
        self.threshold_ = (
            float(self.unknown_threshold)
            if self.unknown_threshold is not None
            else self._learn_threshold(labels, group)
        )
        return self

    def _learn_threshold(self, labels: np.ndarray, group: np.ndarray) -> float:
        """A distance that strangers rarely get under, estimated by leaving one person out.

        A training crop's nearest crop of another person is what a stranger's nearest
        enrolled crop looks like; its distance to its own person's other crops is what a
        known face looks like. With one person only the latter exists.
        """
        # At most THRESHOLD_QUERIES crops ask (evenly spread): all-pairs distances among
        # a thousand crops would dominate enrollment, and a few hundred fix a quantile well.
        queries = np.unique(
            np.linspace(0, len(labels) - 1, min(len(labels), THRESHOLD_QUERIES)).astype(int)
        )
        with _one_blas_thread():
            distances = self._distances(self.features_[queries], self.features_)
        same = labels[queries, None] == labels[None, :]
        own = group[queries, None] == group[None, :]  # itself and its mirror image
        genuine = np.where(same & ~own, distances, np.inf).min(axis=1)
        genuine = genuine[np.isfinite(genuine)]
        if len(self.classes_) >= 2:
            impostor = np.where(~same, distances, np.inf).min(axis=1)
            return float(np.quantile(impostor, self.threshold_far))
        if len(genuine) == 0:
            return float("inf")  # a single crop: nothing to learn a spread from
        # With one person the spread of their own faces is all there is; going beyond it
        # let the simulated world's second person (the first one mirrored and recoloured) in.
        return float(genuine.max())

    # -- prediction ---------------------------------------------------------------------

    def identify(self, X: Sequence[np.ndarray]) -> list[Identity]:
        """An Identity per crop."""
        images = _as_batch(X)
        label, dist = self._nearest(images)
        out = []
        for i, (lab, d) in enumerate(zip(label, dist, strict=True)):
            if self.check_face and not looks_like_face(images[i]):
                out.append(Identity(NO_FACE, float(d)))
            elif d > self.threshold_:
                out.append(Identity(UNKNOWN, float(d)))
            else:
                out.append(Identity(str(self.classes_[lab]), float(d)))
        return out

    def predict(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """A name, UNKNOWN or NO_FACE per crop."""
        return np.array([i.name for i in self.identify(X)], dtype=object)

    def predict_closed(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """The nearest enrolled name per crop, never UNKNOWN (closed-set accuracy)."""
        return self.classes_[self._nearest(_as_batch(X))[0]]

    def _nearest(self, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not hasattr(self, "model_"):
            raise ValueError("the face recognizer is not trained yet (call fit first)")
        if images.shape[1:] != self.shape_:
            raise ValueError(f"crops must be {self.shape_}, got {images.shape[1:]}")
        with _one_blas_thread():
            d = self._distances(self._features(images), self.features_)
        if self.method_ == "eigen":
            # Training crops lie in the face space, a query need not: its distance from the
            # space (the same for every training crop) completes the Euclidean distance, so a
            # stranger is not near someone merely because their projections are close.
            d = np.sqrt(d**2 + self._residual(images)[:, None] ** 2)
        best = d.argmin(axis=1)
        return self.labels_[best], d[np.arange(len(d)), best]

    # -- the metric of each method --------------------------------------------------------

    def _prepare(self, images: np.ndarray) -> np.ndarray:
        if self.method_ == "eigen":
            return np.stack([cv2.GaussianBlur(i, (0, 0), 2.0) for i in images])
        return images

    def _features(self, images: np.ndarray) -> np.ndarray:
        """Points compared by _distances: subspace coordinates, or root LBP histograms."""
        if self.method_ == "lbph":
            return self.model_.transform(images)
        flat = self._prepare(images).reshape(len(images), -1).astype(np.float64)
        return (flat - self.mean_) @ self.components_

    def _residual(self, images: np.ndarray) -> np.ndarray:
        flat = self._prepare(images).reshape(len(images), -1).astype(np.float64) - self.mean_
        return np.linalg.norm(flat - (flat @ self.components_) @ self.components_.T, axis=1)

    def _distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if self.method_ == "fisher":
            a = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
            b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
            return 1.0 - a @ b.T
        if self.method_ == "lbph":
            # Hellinger distance, ranking like OpenCV's chi-square at one matrix product: the
            # root histograms all have squared norm `cells`. (b @ a.T).T is BLAS's fast path.
            cells = self.model_.grid**2
            if self.mirror_columns_ is None:
                similarity = (b @ a.T).T
            else:  # the query and its mirror image in one product: the gallery is read once
                both = (b @ np.concatenate([a, a[:, self.mirror_columns_]]).T).T
                similarity = np.maximum(both[: len(a)], both[len(a) :])
            return np.sqrt(np.maximum(2.0 * (cells - similarity), 0.0))
        sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
        return np.sqrt(np.maximum(sq, 0.0))


@lru_cache(maxsize=1)
def _blas() -> ThreadpoolController:
    return ThreadpoolController()


def _one_blas_thread():
    """Run the products below on one BLAS thread.

    They are small (a few queries against hundreds of crops): OpenBLAS's threads cost more
    than they save, and with the other core busy a single-face query took 20 ms, not 1.
    """
    return _blas().limit(limits=1, user_api="blas")


def _create(method: str):
    if method == "eigen":
        return cv2.face.EigenFaceRecognizer_create()
    return cv2.face.FisherFaceRecognizer_create()


class LBPHistograms:
    """Root (square-rooted) spatial histograms of LBP codes, radius `radius`, 8 neighbours.

    Each of the grid x grid cells holds a normalised histogram of all 256 codes, or
    with `uniform` of the 58 uniform patterns plus one bin for the rest (the u2 mapping:
    4x fewer bins, so a single-face query costs a quarter, but on AT&T with 10
    strangers it rejected them worse: tar 0.89 against 0.90 at the same far). Every
    cell sums to 1 before the square root, so every feature vector has squared norm
    grid**2 and the Hellinger distance between two is one dot product.
    """

    def __init__(self, radius: int = 2, grid: int = 8, uniform: bool = False):
        self.radius = radius
        self.grid = grid
        self.uniform = uniform

    @property
    def bins(self) -> int:
        return int(self._mapping().max()) + 1

    def _mapping(self) -> np.ndarray:
        return _uniform_bins() if self.uniform else np.arange(256)

    def transform(self, images: np.ndarray) -> np.ndarray:
        """Features, one row per crop, of a (n, h, w) uint8 batch."""
        n, h, w = images.shape
        r = self.radius
        if min(h, w) <= 2 * r + self.grid:
            raise ValueError(f"LBP needs crops larger than {2 * r + self.grid} pixels, got {h}x{w}")
        codes = self._mapping()[self._codes(images)]
        rows, cols = _cells(h - 2 * r, self.grid), _cells(w - 2 * r, self.grid)
        cell = (rows[:, None] * self.grid + cols[None, :]).ravel()
        cells = self.grid * self.grid
        index = (np.arange(n)[:, None] * cells + cell[None, :]) * self.bins
        index = index + codes.reshape(n, -1)
        counts = np.bincount(index.ravel(), minlength=n * cells * self.bins)
        counts = counts.reshape(n, cells, self.bins).astype(np.float32)
        counts /= counts.sum(axis=2, keepdims=True)
        return np.sqrt(counts).reshape(n, -1)

    def mirror_columns(self) -> np.ndarray:
        """Columns that turn a crop's features into those of its mirror image: f[:, cols]."""
        g = self.grid
        code_of = np.array([_mirror_code(c) for c in range(256)])
        bin_of_mirror = np.zeros(self.bins, int)
        mapping = self._mapping()
        bin_of_mirror[mapping] = mapping[code_of]
        source = np.empty(g * g * self.bins, int)
        for gy in range(g):
            for gx in range(g):
                dest, src = (gy * g + gx) * self.bins, (gy * g + g - 1 - gx) * self.bins
                source[dest + bin_of_mirror] = src + np.arange(self.bins)
        return source

    def _codes(self, images: np.ndarray) -> np.ndarray:
        """The 8-bit LBP code of every pixel at least `radius` from the border."""
        n, h, w = images.shape
        r = self.radius
        centre = images[:, r : h - r, r : w - r]
        codes = np.zeros(centre.shape, np.uint8)
        # Stacked crops form one tall image: a kernel reaching `radius` rows across a seam
        # only touches the border rows that are cut away afterwards.
        tall = images.reshape(n * h, w).astype(np.float32)
        centre_f = centre.astype(np.float32)
        for bit in range(NEIGHBOURS):
            dx, dy = _offset(r, bit)
            if dx == round(dx) and dy == round(dy):
                # Neighbours on the axes are pixels: compare shifted views, no interpolation.
                x, y = int(round(dx)), int(round(dy))
                t = images[:, r + y : h - r + y, r + x : w - r + x]
                codes |= (t > centre).astype(np.uint8) << bit
            else:
                t = cv2.filter2D(tall, -1, _bilinear_kernel(r, bit))
                t = t.reshape(n, h, w)[:, r : h - r, r : w - r]
                # The margin keeps float round-off of equal pixels from counting as brighter.
                codes |= ((t - centre_f) > 1e-3).astype(np.uint8) << bit
        return codes


def _offset(radius: int, bit: int) -> tuple[float, float]:
    """Where neighbour `bit` lies, rounded so that axis neighbours are exact pixels."""
    angle = 2 * math.pi * bit / NEIGHBOURS
    return round(radius * math.cos(angle), 9), round(-radius * math.sin(angle), 9)


@lru_cache(maxsize=8)
def _bilinear_kernel(radius: int, bit: int) -> np.ndarray:
    dx, dy = _offset(radius, bit)
    fx, fy = math.floor(dx), math.floor(dy)
    tx, ty = dx - fx, dy - fy
    kernel = np.zeros((2 * radius + 1, 2 * radius + 1), np.float32)
    for y, x, weight in (
        (fy, fx, (1 - tx) * (1 - ty)),
        (fy, fx + 1, tx * (1 - ty)),
        (fy + 1, fx, (1 - tx) * ty),
        (fy + 1, fx + 1, tx * ty),
    ):
        kernel[y + radius, x + radius] += weight
    return kernel


def _mirror_code(code: int) -> int:
    """The code of a pixel in the mirrored crop: neighbour n swaps with neighbour 4 - n."""
    return sum(((code >> ((NEIGHBOURS // 2 - n) % NEIGHBOURS)) & 1) << n for n in range(8))


@lru_cache(maxsize=1)
def _uniform_bins() -> np.ndarray:
    """The u2 mapping: a bin per pattern with at most two 0/1 transitions, one for the rest."""
    bins = np.zeros(256, int)
    uniform = [c for c in range(256) if bin(c ^ ((c >> 1) | ((c & 1) << 7))).count("1") <= 2]
    bins[:] = len(uniform)
    bins[uniform] = np.arange(len(uniform))
    return bins


def _cells(length: int, grid: int) -> np.ndarray:
    """The grid cell of each pixel along one axis, split evenly (symmetric for a mirror)."""
    return np.arange(length) * grid // length


def _as_batch(X: Sequence[np.ndarray]) -> np.ndarray:
    images = [np.asarray(x) for x in X]
    if not images:
        return np.zeros((0, 0, 0), np.uint8)
    shapes = {i.shape for i in images}
    if len(shapes) != 1 or images[0].ndim != 2 or images[0].dtype != np.uint8:
        raise ValueError(f"face crops must be uint8 grey images of one size, got {sorted(shapes)}")
    return np.stack(images)


@lru_cache(maxsize=1)
def _frontal() -> cv2.CascadeClassifier:
    return cv2.CascadeClassifier(
        str(Path(cv2.data.haarcascades) / "haarcascade_frontalface_default.xml")
    )


def looks_like_face(crop: np.ndarray) -> bool:
    """Whether the frontal cascade finds a face filling most of the crop."""
    side = min(crop.shape)
    padded = cv2.copyMakeBorder(
        crop, side // 5, side // 5, side // 5, side // 5, cv2.BORDER_REPLICATE
    )
    found = _frontal().detectMultiScale(padded, 1.1, 3, minSize=(side // 2, side // 2))
    return len(found) > 0
