"""Who a face crop belongs to: Eigenfaces, Fisherfaces or LBPH (OpenCV's cv2.face), open set.

scikit-learn conventions: configuration in __init__, `fit(X, y)` learns, `predict(X)`
never does. X is a sequence of equal-sized uint8 grey crops, y their names. Besides
the enrolled names, predictions can be UNKNOWN (a face, but nobody enrolled: its
distance to every enrolled face exceeds `threshold_`, learned from the enrolled
data) and NO_FACE (the crop holds no face by the frontal cascade).

Choices measured on AT&T (chosen on sweep seeds 100-107, reported by
benchmarks/bench_faces.py on the issue's seeds 0-4): the subspace methods see 16x16
crops and learn from copies shifted by 3 % of the side as well; Fisherfaces are
compared by cosine distance in their subspace (OpenCV's Euclidean nearest neighbour
is worse there).
LBPH is computed here rather than by cv2.face (radius 2, 4x4 cells, Hellinger
distance, the query's mirror image compared too): OpenCV yields LBP histograms only
from train() and compares a query with each training crop in a loop, which made
enrollment and prediction too slow; vectorised, a batch of crops is a few
whole-array operations and a query one matrix product.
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

from perception.face_crops import Preprocessing, shifted

log = logging.getLogger(__name__)

METHODS = ("eigen", "fisher", "lbph")
UNKNOWN = "Unknown"
NO_FACE = "No face"
THRESHOLD_QUERIES = 200
NEIGHBOURS = 8  # LBP samples per pixel
# Each method's measured input (AT&T sweep seeds): at 16x16 the subspace methods' nearest
# neighbour is as accurate as at 100x100, and cv2.face's eigen-decomposition stays 256x256
# however many crops are enrolled (1000 crops of 32x32 took it 23 s).
PREPROCESSING = {
    "eigen": Preprocessing(size=16),
    "fisher": Preprocessing(size=16),
    "lbph": Preprocessing(),
}
# Learning from eight copies shifted by 3 % (AT&T sweep seeds 100-107, 16x16): Eigenfaces
# 0.947 -> 0.973, Fisherfaces 0.964 -> 0.984. Mirrored copies on top gained Eigenfaces
# 0.001 at twice the gallery and cost Fisherfaces 0.005; rotated (5 degrees) or scaled (5 %)
# copies gained nothing. LBPH's coarse
# cells tolerate shifts already, and 9x the gallery would cost its prediction time.
SHIFT = {"eigen": 0.03, "fisher": 0.03, "lbph": 0.0}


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
        threshold_far: float = 0.03,
        mirror: bool = True,
        check_face: bool = False,
        preprocessing: Preprocessing | None = None,
        shift: float | None = None,
        lbp_grid: int = 4,
        fisher_pca: int = 100,
    ):
        """Settings, stored unchanged.

        `threshold_far`: the share of enrolled impostor pairs the learned threshold lets
        in (0.03 let in 2.7 % of 10 strangers with LBPH on the sweep seeds); `mirror`:
        LBPH also compares the query's mirror image; `preprocessing` and `shift` (the
        shifted copies learned from, as a fraction of the side; 0 for none) default to
        the method's measured PREPROCESSING and SHIFT; `lbp_grid`: LBPH's cells per side;
        `fisher_pca`: the principal axes Fisherfaces' LDA works on.
        """
        self.method = method
        self.unknown_threshold = unknown_threshold
        self.threshold_far = threshold_far
        self.mirror = mirror
        self.check_face = check_face
        self.preprocessing = preprocessing
        self.shift = shift
        self.lbp_grid = lbp_grid
        self.fisher_pca = fisher_pca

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
        self.preprocessing_ = self.preprocessing or PREPROCESSING[self.method_]
        self.shift_ = SHIFT[self.method_] if self.shift is None else float(self.shift)
        if not 0.0 <= self.shift_ <= 0.25:
            raise ValueError(f"face shift {self.shift_}: a fraction of the crop side, 0 to 0.25")
        if self.lbp_grid < 1:
            raise ValueError(f"lbp_grid {self.lbp_grid}: needs one cell or more")
        self.shape_ = images.shape[1:]
        # A crop's shifted copies share its group: they are not other faces of the person.
        group = np.arange(len(images))
        if self.shift_:
            copies = shifted(images, self.shift_)
            images = np.concatenate([images, *copies])
            labels, group = np.tile(labels, 1 + len(copies)), np.tile(group, 1 + len(copies))
        self.labels_ = labels
        prepared = self.preprocessing_.apply(images)
        if self.method_ == "lbph":
            # Comparing the query's mirror image too gives the distances a mirrored gallery
            # would, at half the gallery.
            self.model_ = LBPHistograms(grid=self.lbp_grid)
            self.mirror_columns_ = self.model_.mirror_columns() if self.mirror else None
        else:
            self.model_, self.mean_, self.components_ = self._fit_subspace(prepared, labels)
        self.features_ = self._features(prepared)
        # What every query's distances need of the gallery, computed once rather than per query.
        self.sq_norms_ = (self.features_**2).sum(axis=1)
        self.threshold_ = (
            float(self.unknown_threshold)
            if self.unknown_threshold is not None
            else self._learn_threshold(labels, group, prepared)
        )
        return self

    def _learn_threshold(
        self, labels: np.ndarray, group: np.ndarray, prepared: np.ndarray
    ) -> float:
        """A distance that strangers rarely get under, estimated by leaving one person out.

        A training crop's nearest crop of another person is what a stranger's nearest
        enrolled crop looks like; its distance to its own person's other crops is what a
        known face looks like. With one person only the latter exists.
        """
        if self.method_ == "fisher" and len(self.classes_) >= 3:
            return self._fisher_stranger_threshold(labels, prepared)
        queries = _spread(np.arange(len(labels)))
        with _one_blas_thread():
            distances = self._distances(self.features_[queries])
        same = labels[queries, None] == labels[None, :]
        own = group[queries, None] == group[None, :]  # itself and its shifted copies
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

    def _fisher_stranger_threshold(self, labels: np.ndarray, prepared: np.ndarray) -> float:
        """The threshold from a third of the people playing strangers to the others.

        Fisherfaces are fitted to pull the enrolled people apart, so enrolled people lie
        further from each other than a stranger lies from them (AT&T, 10 strangers: far
        0.13-0.21 with the leave-one-person-out threshold). A second model fitted without
        the strangers sees them as the running model will see real ones (seeds 100-107:
        far 0.014, tar 0.86).
        """
        strangers = labels % 3 == 0
        _, mean, components = self._fit_subspace(prepared[~strangers], labels[~strangers])
        points = _subspace_points(prepared, mean, components, unit=True)
        queries = _spread(np.flatnonzero(strangers))
        with _one_blas_thread():
            nearest = (1.0 - points[queries] @ points[~strangers].T).min(axis=1)
        return float(np.quantile(nearest, self.threshold_far))

    def _fit_subspace(self, prepared: np.ndarray, labels: np.ndarray):
        """cv2.face's model of the method on the crops, and its mean and projection.

        Fisherfaces first project onto `fisher_pca` principal axes (at least one fewer
        than the people, as the LDA needs): OpenCV's LDA decomposes a pixels x pixels
        matrix, 0.7 s at 16x16, 0.07 s on 100 axes, and accuracy stays (AT&T sweep seeds
        100-107: 0.984 against 0.986).
        """
        model = _create(self.method_)
        if self.method_ == "eigen":
            model.train(list(prepared), labels.astype(np.int32))
            return model, model.getMean().reshape(1, -1), model.getEigenVectors()
        flat = prepared.reshape(len(prepared), -1).astype(np.float64)
        mean, axes = _principal_axes(flat, max(self.fisher_pca, len(np.unique(labels)) - 1))
        coordinates = ((flat - mean) @ axes).astype(np.float32)
        model.train(list(coordinates[:, None, :]), labels.astype(np.int32))
        # The two projections as one: ((x - m) A - m2) W = (x - m - m2 A') A W, A'A = I.
        mean = mean + model.getMean().reshape(1, -1) @ axes.T
        return model, mean, axes @ model.getEigenVectors()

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
        prepared = self.preprocessing_.apply(images)
        with _one_blas_thread():
            d = self._distances(self._features(prepared))
        if self.method_ == "eigen":
            # Training crops lie in the face space, a query need not: its distance from the
            # space (the same for every training crop) completes the Euclidean distance, so a
            # stranger is not near someone merely because their projections are close.
            d = np.sqrt(d**2 + self._residual(prepared)[:, None] ** 2)
        best = d.argmin(axis=1)
        return self.labels_[best], d[np.arange(len(d)), best]

    # -- the metric of each method --------------------------------------------------------

    def _features(self, prepared: np.ndarray) -> np.ndarray:
        """Points compared by _distances: subspace coordinates (Fisherfaces: of unit length),
        or root LBP histograms; float32, as the gallery is read whole for every query."""
        if self.method_ == "lbph":
            return self.model_.transform(prepared)
        # Fisherfaces' cosine distance is then 1 - the product of two points.
        return _subspace_points(
            prepared, self.mean_, self.components_, unit=self.method_ == "fisher"
        )

    def _residual(self, prepared: np.ndarray) -> np.ndarray:
        flat = prepared.reshape(len(prepared), -1).astype(np.float64) - self.mean_
        return np.linalg.norm(flat - (flat @ self.components_) @ self.components_.T, axis=1)

    def _distances(self, a: np.ndarray) -> np.ndarray:
        """Distances of the points `a` (from _features) to every point of the gallery."""
        # (gallery @ a.T).T is BLAS's fast path for a few queries against many crops.
        if self.method_ == "lbph" and self.mirror_columns_ is not None:
            # The query and its mirror image in one product: the gallery is read once.
            both = (self.features_ @ np.concatenate([a, a[:, self.mirror_columns_]]).T).T
            similarity = np.maximum(both[: len(a)], both[len(a) :])
        else:
            similarity = (self.features_ @ a.T).T
        if self.method_ == "fisher":
            return 1.0 - similarity
        if self.method_ == "lbph":
            # Hellinger distance, ranking like OpenCV's chi-square at one matrix product: the
            # root histograms all have squared norm `cells`.
            return np.sqrt(np.maximum(2.0 * (self.model_.grid**2 - similarity), 0.0))
        sq = (a * a).sum(axis=1)[:, None] + self.sq_norms_[None, :] - 2.0 * similarity
        return np.sqrt(np.maximum(sq, 0.0))


def _principal_axes(flat: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The mean row and the `count` (at most) principal axes of the rows, as columns."""
    mean = flat.mean(axis=0, keepdims=True)
    centred = flat - mean
    count = min(count, flat.shape[1], max(len(flat) - 1, 1))
    with _one_blas_thread():  # small problems: threads only wait for each other
        if len(flat) >= flat.shape[1]:
            _, vectors = np.linalg.eigh(centred.T @ centred)  # ascending eigenvalues
            return mean, vectors[:, ::-1][:, :count]
        # Fewer rows than pixels: the rows' Gram matrix has the same nonzero spectrum.
        _, vectors = np.linalg.eigh(centred @ centred.T)
        axes = centred.T @ vectors[:, ::-1][:, :count]
    return mean, axes / np.maximum(np.linalg.norm(axes, axis=0, keepdims=True), 1e-12)


def _subspace_points(
    prepared: np.ndarray, mean: np.ndarray, components: np.ndarray, unit: bool
) -> np.ndarray:
    """Coordinates of crops in a cv2.face subspace (of unit length with `unit`), float32."""
    flat = prepared.reshape(len(prepared), -1).astype(np.float64)
    points = ((flat - mean) @ components).astype(np.float32)
    if unit:
        points /= np.maximum(np.linalg.norm(points, axis=1, keepdims=True), 1e-12)
    return points


def _spread(indices: np.ndarray) -> np.ndarray:
    """At most THRESHOLD_QUERIES of `indices`, evenly spread.

    All-pairs distances among thousands of crops would dominate enrollment, and a few
    hundred fix a quantile well.
    """
    picks = np.linspace(0, len(indices) - 1, min(len(indices), THRESHOLD_QUERIES)).astype(int)
    return indices[np.unique(picks)]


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
    with `uniform` of the 58 uniform patterns plus one bin for the rest (the u2 mapping).
    On AT&T sweep seeds, 4x4 cells of 256 codes beat the 8x8 of OpenCV's default
    (accuracy 0.989 against 0.974 on seeds 100-107; with 10 strangers on seeds 100-105,
    tar 0.92 against 0.88 at the same far, 0.027) with a quarter of the features, so a
    single-face query reads a quarter of the gallery. Uniform patterns let strangers in
    more often at any cell count from 5 to 8 (far 0.04-0.06 against 0.01-0.03). Every
    cell sums to 1 before the square root, so every feature vector has squared norm
    grid**2 and the Hellinger distance between two is one dot product.
    """

    def __init__(self, radius: int = 2, grid: int = 4, uniform: bool = False):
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
