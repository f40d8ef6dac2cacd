"""Face crops for recognition: grey, aligned by the eyes when found, 100x100, light-normalised.

cob_people_detection normalises crops to 100x100; the eyes (OpenCV's eye cascade
in the upper half of the face box) fix roll and scale when both are found. The
quality figures let enrollment reject blurred, tiny or badly posed crops.
A recogniser brings stored crops to its own input with a `Preprocessing` (light,
size) and may learn from `shifted` copies of them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from perception.geometry import Box

CROP_SIZE = 100
ILLUMINATION = ("none", "clahe", "tan_triggs")
# Where aligned eyes land in the crop, as fractions of its side.
_EYE_Y, _EYE_GAP = 0.36, 0.42


@dataclass(frozen=True)
class FaceCrop:
    """A normalised crop and how good it is for enrollment."""

    image: np.ndarray  # CROP_SIZE x CROP_SIZE uint8
    sharpness: float  # variance of the Laplacian of the unnormalised crop
    face_px: float  # side of the face box in the frame, pixels
    eyes_found: bool
    roll_deg: float  # eye line against the horizontal (0 when no eyes were found)
    off_centre: float  # eye midpoint off the box centre, in box widths (a yaw cue)


def normalise_illumination(gray: np.ndarray, method: str = "none") -> np.ndarray:
    """The crop with lighting evened out by `method` (one of ILLUMINATION)."""
    if method == "none":
        return gray
    if method == "clahe":
        return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(gray)
    if method == "tan_triggs":
        return tan_triggs(gray)
    raise ValueError(f"illumination {method!r}: use one of {', '.join(ILLUMINATION)}")


def tan_triggs(
    gray: np.ndarray,
    gamma: float = 0.2,
    sigma0: float = 1.0,
    sigma1: float = 2.0,
    alpha: float = 0.1,
    tau: float = 10.0,
) -> np.ndarray:
    """Tan & Triggs (2010): gamma, difference of Gaussians, contrast equalisation."""
    image = np.power(gray.astype(np.float32), gamma)
    image = cv2.GaussianBlur(image, (0, 0), sigma0) - cv2.GaussianBlur(image, (0, 0), sigma1)
    image /= np.power(np.mean(np.abs(image) ** alpha), 1.0 / alpha) + 1e-8
    image /= np.power(np.mean(np.minimum(np.abs(image), tau) ** alpha), 1.0 / alpha) + 1e-8
    image = tau * np.tanh(image / tau)
    return cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


@dataclass(frozen=True)
class Preprocessing:
    """What a recogniser does to every crop before comparing: light, then size."""

    illumination: str = "none"  # one of ILLUMINATION
    size: int | None = None  # side of the square the crop is resized to; None keeps it

    def __post_init__(self):
        if self.illumination not in ILLUMINATION:
            raise ValueError(
                f"illumination {self.illumination!r}: use one of {', '.join(ILLUMINATION)}"
            )
        if self.size is not None and self.size < 8:
            raise ValueError(f"preprocessing size {self.size}: needs 8 pixels or more")

    def apply(self, images: np.ndarray) -> np.ndarray:
        """The (n, h, w) uint8 batch, each crop light-normalised and resized."""
        same_size = self.size is None or images.shape[1:] == (self.size, self.size)
        if self.illumination == "none" and same_size:
            return images
        out = [normalise_illumination(i, self.illumination) for i in images]
        if self.size is not None:
            side = (self.size, self.size)
            out = [cv2.resize(i, side, interpolation=cv2.INTER_AREA) for i in out]
        return np.stack(out) if out else images


def shifted(images: np.ndarray, fraction: float) -> list[np.ndarray]:
    """Eight copies of the (n, h, w) batch moved by `fraction` of its side along and across.

    A detector's box wanders by a few pixels between frames; learning from shifted
    copies makes the subspace methods tolerate it (see SHIFT in perception/recognizer.py).
    """
    n, h, w = images.shape
    dx, dy = fraction * w, fraction * h
    copies = []
    for sx, sy in itertools.product((-dx, 0, dx), (-dy, 0, dy)):
        if not (sx or sy):
            continue
        move = np.float32([[1, 0, sx], [0, 1, sy]])
        copies.append(
            np.stack(
                [cv2.warpAffine(i, move, (w, h), borderMode=cv2.BORDER_REPLICATE) for i in images]
            )
        )
    return copies


class FaceCropper:
    """Cuts normalised crops out of grey frames; the eye cascade loads on first use."""

    def __init__(self, size: int = CROP_SIZE, illumination: str = "none", align: bool = True):
        if illumination not in ILLUMINATION:
            raise ValueError(f"illumination {illumination!r}: use one of {', '.join(ILLUMINATION)}")
        self.size = size
        self.illumination = illumination
        self.align = align
        self._eyes: cv2.CascadeClassifier | None = None

    def crop(self, gray: np.ndarray, box: Box) -> FaceCrop:
        """The crop of the face in `box` of the grey frame `gray`."""
        if gray.ndim != 2 or gray.dtype != np.uint8:
            raise ValueError(f"face crop needs a uint8 grey image, got {gray.shape} {gray.dtype}")
        eyes = self._find_eyes(gray, box) if self.align else None
        if eyes is not None:
            (lx, ly), (rx, ry) = eyes
            roll = math.degrees(math.atan2(ry - ly, rx - lx))
            scale = (_EYE_GAP * self.size) / max(math.hypot(rx - lx, ry - ly), 1.0)
            mid = ((lx + rx) / 2, (ly + ry) / 2)
            matrix = cv2.getRotationMatrix2D(mid, roll, scale)
            matrix[0, 2] += self.size / 2 - mid[0]
            matrix[1, 2] += _EYE_Y * self.size - mid[1]
            raw = cv2.warpAffine(
                gray,
                matrix,
                (self.size, self.size),
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            off = abs(mid[0] - box.center[0]) / max(box.width, 1.0)
        else:
            raw, roll, off = self._square(gray, box), 0.0, 0.0
        sharpness = float(cv2.Laplacian(raw, cv2.CV_64F).var())
        image = normalise_illumination(raw, self.illumination)
        return FaceCrop(image, sharpness, min(box.width, box.height), eyes is not None, roll, off)

    def normalise(self, face: np.ndarray) -> np.ndarray:
        """A ready-cut face image (any size, grey or BGR) brought to the crop format."""
        gray = face if face.ndim == 2 else cv2.cvtColor(face, cv2.COLOR_BGR2GRAY)
        h, w = gray.shape
        return (
            self.crop(gray, Box(0, 0, w, h)).image
            if self.align
            else normalise_illumination(
                cv2.resize(gray, (self.size, self.size), interpolation=cv2.INTER_AREA),
                self.illumination,
            )
        )

    def _square(self, gray: np.ndarray, box: Box) -> np.ndarray:
        h, w = gray.shape
        x1, y1 = max(int(round(box.x1)), 0), max(int(round(box.y1)), 0)
        x2, y2 = min(int(round(box.x2)), w), min(int(round(box.y2)), h)
        if x2 - x1 < 2 or y2 - y1 < 2:
            raise ValueError(f"face box {box} lies outside the {w}x{h} image")
        return cv2.resize(gray[y1:y2, x1:x2], (self.size, self.size), interpolation=cv2.INTER_AREA)

    def _find_eyes(self, gray: np.ndarray, box: Box):
        """Left and right eye centres in frame pixels, or None unless both are found plausibly."""
        if self._eyes is None:
            self._eyes = _load_cascade("haarcascade_eye.xml")
        h, w = gray.shape
        x1, y1 = max(int(box.x1), 0), max(int(box.y1), 0)
        x2, y2 = min(int(box.x2), w), min(int(box.y1 + box.height * 0.6), h)
        if x2 - x1 < 20 or y2 - y1 < 12:
            return None
        side = x2 - x1
        found = self._eyes.detectMultiScale(
            gray[y1:y2, x1:x2],
            1.1,
            3,
            minSize=(max(side // 8, 5),) * 2,
            maxSize=(max(side // 3, 6),) * 2,
        )
        centres = [(x1 + x + ew / 2, y1 + y + eh / 2) for x, y, ew, eh in found]
        left = [c for c in centres if c[0] < x1 + side / 2]
        right = [c for c in centres if c[0] >= x1 + side / 2]
        if not left or not right:
            return None
        # The pair closest to level is the likeliest pair of eyes (eyebrows and nostrils fool it).
        pair = min(((a, b) for a in left for b in right), key=lambda p: abs(p[0][1] - p[1][1]))
        if pair[1][0] - pair[0][0] < side * 0.25:
            return None
        return pair


def _load_cascade(name: str) -> cv2.CascadeClassifier:
    path = Path(cv2.data.haarcascades) / name
    cascade = cv2.CascadeClassifier(str(path))
    if cascade.empty():
        raise ValueError(f"eye cascade: cannot load {path}")
    return cascade
