"""Who a face crop belongs to: Eigenfaces, Fisherfaces or LBPH (OpenCV's cv2.face), open set.

scikit-learn conventions: configuration in __init__, `fit(X, y)` learns, `predict(X)`
never does. X is a sequence of equal-sized uint8 grey crops, y their names. Besides
the enrolled names, predictions can be UNKNOWN (a face, but nobody enrolled: its
distance to every enrolled face exceeds `threshold_`, learned from the enrolled
data) and NO_FACE (the crop holds no face by the frontal cascade).

Choices measured on AT&T (benchmarks/bench_faces.py): training on every crop and
its mirror image; LBPH with radius 2; Eigenfaces on slightly blurred crops;
Fisherfaces compared by cosine distance in their subspace (OpenCV's Euclidean
nearest neighbour is worse there).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

log = logging.getLogger(__name__)

METHODS = ("eigen", "fisher", "lbph")
UNKNOWN = "Unknown"
NO_FACE = "No face"
THRESHOLD_QUERIES = 200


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
        if self.mirror and self.method_ != "fisher":
            images = np.concatenate([images, images[:, :, ::-1]])
            labels, group = np.concatenate([labels, labels]), np.concatenate([group, group])
        self.labels_ = labels
        self.shape_ = images.shape[1:]
        self.model_ = _create(self.method_)
        self.model_.train(list(self._prepare(images)), labels.astype(np.int32))
        if self.method_ == "lbph":
            self.features_ = _sqrt_histograms(self.model_.getHistograms())
        else:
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
        # At most THRESHOLD_QUERIES crops ask (evenly spread): the all-pairs distances of
        # 1000 LBP histograms would cost seconds, and a few hundred fix a quantile well.
        queries = np.unique(
            np.linspace(0, len(labels) - 1, min(len(labels), THRESHOLD_QUERIES)).astype(int)
        )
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
            # cv2.face computes LBP histograms only inside train(): a throwaway model on
            # the query crops yields theirs in one call.
            probe = _create("lbph")
            probe.train(list(images), np.zeros(len(images), np.int32))
            return _sqrt_histograms(probe.getHistograms())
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
        # Euclidean; for LBPH on root histograms this is the Hellinger distance, which ranks
        # like OpenCV's chi-square but costs one matrix product instead of a loop.
        sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
        return np.sqrt(np.maximum(sq, 0.0))


def _create(method: str):
    if method == "eigen":
        return cv2.face.EigenFaceRecognizer_create()
    if method == "fisher":
        return cv2.face.FisherFaceRecognizer_create()
    return cv2.face.LBPHFaceRecognizer_create(radius=2, neighbors=8, grid_x=8, grid_y=8)


def _sqrt_histograms(histograms: Sequence[np.ndarray]) -> np.ndarray:
    return np.sqrt(np.stack([h.ravel() for h in histograms]).astype(np.float32))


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
