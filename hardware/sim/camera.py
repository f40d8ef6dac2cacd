"""A simulated camera on the head: renders the room, the table and the people from the
head's true pose.

Rendering follows the pinhole model of `geometry.Pinhole` exactly: the background
is the panorama resampled through it, the world's table and its objects are drawn
as the depth camera sees them (table_view), each face is placed on its ground-truth
box, then come a slow lighting drift and seeded sensor noise. People are flat at
their distance: drawn farthest first, with the table's pixels (each with its own
range) drawn between them, so a person behind the table's far edge is hidden below
it and one in front of the table covers it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from geometry import Pinhole
from hardware.protocols import DeviceError, Frame, HeadPose
from hardware.sim.table_view import TableLayer, TableView
from hardware.sim.world import (
    FACE_BOX_IN_IMAGE,
    FACE_HEIGHT_M,
    FACE_WIDTH_M,
    FaceTruth,
    Person,
    World,
)

DEVICE = "simulated camera"
_NOISE_MARGIN = 48  # the noise bank is this much larger than a frame; frames use shifted crops
_SHIFT = 4  # cv2 drawing takes coordinates with this many fractional bits
_ONE = 1 << _SHIFT


class SimulatedCamera:
    """Implements Camera: `read` renders what the head sees at the world's current time."""

    name = DEVICE

    def __init__(
        self,
        world: World,
        width: int = 640,
        height: int = 480,
        fov_deg: tuple[float, float] = (58.0, 45.0),
        noise_sigma: float = 3.0,
        lighting_drift: float = 0.04,
        seed: int | None = None,
    ):
        self.world = world
        self.width, self.height = width, height
        self.fov_deg = fov_deg
        self.pinhole = Pinhole.from_fov(width, height, fov_deg)
        self.seed = world.seed if seed is None else seed
        self._open = False
        self._index = 0
        self._lighting_drift = lighting_drift
        self._lighting_phase = np.random.default_rng([self.seed, 1]).uniform(0, 2 * math.pi, 2)
        pano = world.panorama
        # One wrapped column each side lets bilinear sampling cross azimuth 180.
        self._pano = np.concatenate([pano.image[:, -1:], pano.image, pano.image[:, :1]], axis=1)
        # Directions of pixel centres relative to the optical axis, in degrees.
        self._daz = np.degrees(
            np.arctan((self.pinhole.cx - (np.arange(width) + 0.5)) / self.pinhole.fx)
        )
        self._del = np.degrees(
            np.arctan((self.pinhole.cy - (np.arange(height) + 0.5)) / self.pinhole.fy)
        )
        noise = np.random.default_rng([self.seed, 2]).normal(
            0.0, noise_sigma, (height + _NOISE_MARGIN, width + _NOISE_MARGIN, 3)
        )
        noise = np.rint(noise)
        # Saturating uint8 add and subtract are the cheapest way to add signed noise.
        self._noise_up = np.clip(noise, 0, 255).astype(np.uint8)
        self._noise_down = np.clip(-noise, 0, 255).astype(np.uint8)
        self._sprites: dict[Person, _Sprite] = {}
        self._table: TableView | None = None  # made for the world's table when first seen

    def open(self) -> None:
        self._open = True

    def close(self) -> None:
        self._open = False

    def read(self) -> Frame:
        """The view at the world's current time; does not advance time."""
        if not self._open:
            raise DeviceError(DEVICE, "read before open()", "call open() first")
        index = self._index
        self._index += 1
        image = self.render(self.world.head.pose_exact(), index)
        return Frame(t=self.world.t, image=image, index=index)

    def truth(self) -> list[FaceTruth]:
        """Ground truth for the frame `read` would return now."""
        return self.world.truth(self.world.head.pose_exact(), self.width, self.height, self.fov_deg)

    def render(self, pose: HeadPose, index: int = 0) -> np.ndarray:
        """The image from pose at the world's current time; index picks the noise."""
        image = self._background(pose)
        truths = self.world.truth(pose, self.width, self.height, self.fov_deg)
        table = self._table_layer(pose)
        farther = math.inf  # the table's pixels beyond this are drawn already
        # Farthest first, so nearer people cover farther ones and posters.
        for person, truth in sorted(
            zip(self.world.people, truths, strict=True), key=lambda pair: -pair[1].distance_m
        ):
            if table is not None:
                table.paint(image, truth.distance_m, farther)
                farther = truth.distance_m
            self._draw(image, person, truth)
        if table is not None:
            table.paint(image, 0.0, farther)
        return self._expose(image, index)

    def _table_layer(self, pose: HeadPose) -> TableLayer | None:
        scene = self.world.table
        if scene is None:
            return None
        if self._table is None or self._table.scene is not scene:
            self._table = TableView(scene, self.pinhole)
        return self._table.layer(pose)

    def _background(self, pose: HeadPose) -> np.ndarray:
        pano = self.world.panorama
        width = pano.image.shape[1]
        map_x = (pano.x_of(pose.pan + self._daz) % width + 1.0).astype(np.float32)
        map_y = pano.y_of(pose.tilt + self._del).astype(np.float32)
        map_x = np.broadcast_to(map_x, (self.height, self.width))
        map_y = np.broadcast_to(map_y[:, None], (self.height, self.width))
        return cv2.remap(
            self._pano,
            np.ascontiguousarray(map_x),
            np.ascontiguousarray(map_y),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )

    def _draw(self, image: np.ndarray, person: Person, truth: FaceTruth) -> None:
        x1, y1, x2, y2 = truth.box
        if not all(map(math.isfinite, truth.box)):
            return  # behind the camera
        # Everything is sized from the face box: pixels per metre at this distance.
        ppm_x, ppm_y = (x2 - x1) / FACE_WIDTH_M, (y2 - y1) / FACE_HEIGHT_M
        left, top, right, bottom = FACE_BOX_IN_IMAGE
        sprite_w, sprite_h = (x2 - x1) / (right - left), (y2 - y1) / (bottom - top)
        sx, sy = x1 - left * sprite_w, y1 - top * sprite_h
        # Skip whatever lies wholly outside the frame (a body reaches far below the face).
        half_w = max(sprite_w / 2, _TORSO[-1][0] * ppm_x) + _PAPER_M * ppm_x
        below = _PAPER_M * ppm_y if person.is_poster else _TORSO[-1][1] * ppm_y
        cx = (x1 + x2) / 2
        if cx + half_w < 0 or cx - half_w > self.width or sy > self.height or y2 + below < 0:
            return
        sprite = self._sprite(person)
        if person.is_poster:
            _draw_paper(image, sx, sy, sprite_w, sprite_h, ppm_x, ppm_y)
        else:
            _draw_body(image, person, sprite.skin, cx, y2, ppm_x, ppm_y)
        sprite.paste(
            image, sx, sy, sprite_w, sprite_h, sprite.bgra if truth.facing else sprite.back
        )

    def _sprite(self, person: Person) -> _Sprite:
        if person not in self._sprites:
            self._sprites[person] = _Sprite(person)
        return self._sprites[person]

    def _expose(self, image: np.ndarray, index: int) -> np.ndarray:
        t = self.world.t
        drift = self._lighting_drift
        gain = 1.0 + drift * math.sin(2 * math.pi * t / 11.0 + self._lighting_phase[0])
        gain += 0.4 * drift * math.sin(2 * math.pi * t / 3.7 + self._lighting_phase[1])
        image = cv2.convertScaleAbs(image, alpha=gain)
        # Noise is a function of (seed, frame index), not of how often render was called.
        oy, ox = np.random.default_rng([self.seed, 3, index]).integers(0, _NOISE_MARGIN, 2)
        window = (slice(oy, oy + self.height), slice(ox, ox + self.width))
        cv2.add(image, self._noise_up[window], dst=image)
        cv2.subtract(image, self._noise_down[window], dst=image)
        return image


class _Sprite:
    """A person's face image with its opacity, ready to be scaled onto a frame, and the
    back of their head (the head's outline in the colour of their hair)."""

    def __init__(self, person: Person):
        face = person.face_bgr
        h, w = face.shape[:2]
        if person.face_alpha is not None:
            alpha = person.face_alpha.astype(np.float32)
        elif person.is_poster:
            alpha = np.ones((h, w), np.float32)
        else:
            alpha = np.zeros((h, w), np.float32)
            cv2.ellipse(alpha, (w // 2, h // 2), (w // 2, h // 2), 0, 0, 360, 1.0, -1, cv2.LINE_AA)
        self.bgra = np.dstack([face.astype(np.float32), alpha])
        left, top, right, bottom = FACE_BOX_IN_IMAGE
        cheeks = face[
            round(h * (top + 0.6 * (bottom - top))) : round(h * (top + 0.75 * (bottom - top))),
            round(w * (left + 0.2 * (right - left))) : round(w * (left + 0.8 * (right - left))),
        ]
        self.skin = tuple(float(c) for c in np.median(cheeks.reshape(-1, 3), axis=0))
        self.back = _back_of_head(face, alpha)

    def paste(
        self, image: np.ndarray, x: float, y: float, w: float, h: float, bgra: np.ndarray
    ) -> None:
        x0, y0, x1, y1 = round(x), round(y), round(x + w), round(y + h)
        if x1 <= x0 or y1 <= y0:
            return
        shrinking = (x1 - x0) < bgra.shape[1]
        scaled = cv2.resize(
            bgra,
            (x1 - x0, y1 - y0),
            interpolation=cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR,
        )
        # Clip to the frame.
        cx0, cy0 = max(x0, 0), max(y0, 0)
        cx1, cy1 = min(x1, image.shape[1]), min(y1, image.shape[0])
        if cx1 <= cx0 or cy1 <= cy0:
            return
        part = scaled[cy0 - y0 : cy1 - y0, cx0 - x0 : cx1 - x0]
        alpha = part[..., 3:]
        region = image[cy0:cy1, cx0:cx1]
        blended = region.astype(np.float32) * (1.0 - alpha) + part[..., :3] * alpha
        region[:] = np.clip(blended + 0.5, 0, 255).astype(np.uint8)


def _back_of_head(face: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The head seen from behind: its outline filled with the hair's colour (the median
    of the head's top fifth), shaded darker towards the edges like a round head."""
    h, w = alpha.shape
    top = face[: max(h // 5, 1)][alpha[: max(h // 5, 1)] > 0.5]
    hair = np.median(top, axis=0) if len(top) else np.array([40.0, 40.0, 45.0])
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
    shade = 1.0 - 0.35 * np.clip(r2, 0.0, 1.0)
    colour = hair.astype(np.float32)[None, None, :] * shade[..., None]
    return np.dstack([colour, alpha])


def _fixed(x: float) -> int:
    return round(x * _ONE)


# Outline of the shoulders and torso, in metres right of the face centre and
# below the chin (one side; the other mirrors it), and of the skin showing at
# the neck. Plain, with the shoulders well below the chin: a collar or
# shoulders close under the head make Viola-Jones see one big face in head and
# shoulders, most of all in clothes of middle brightness.
_TORSO = ((0.06, 0.125), (0.14, 0.15), (0.2, 0.18), (0.235, 0.23), (0.25, 0.32), (0.255, 1.5))
_NECK = ((-0.045, -0.05), (0.045, -0.05), (0.055, 0.09), (0.1, 0.13), (-0.1, 0.13), (-0.055, 0.09))


def _draw_body(
    image: np.ndarray,
    person: Person,
    skin: tuple[float, ...],
    cx: float,
    chin: float,
    ppm_x: float,
    ppm_y: float,
) -> None:
    """Neck, shoulders and torso under a face whose chin is at row `chin`."""

    def poly(outline: Sequence[tuple[float, float]], colour: tuple[float, ...]) -> None:
        points = [[_fixed(cx + x * ppm_x), _fixed(chin + y * ppm_y)] for x, y in outline]
        cv2.fillPoly(image, [np.asarray(points, np.int32)], colour, cv2.LINE_AA, _SHIFT)

    poly(_NECK, tuple(0.85 * c for c in skin))  # in the chin's shadow
    torso = [(-x, y) for x, y in reversed(_TORSO)] + list(_TORSO)
    poly(torso, tuple(float(c) for c in person.clothing_bgr))


_PAPER_M = 0.05  # how far a poster's sheet and frame reach beyond its picture


def _draw_paper(
    image: np.ndarray, x: float, y: float, w: float, h: float, ppm_x: float, ppm_y: float
) -> None:
    """The sheet a poster face is printed on, with a thin dark frame."""
    for margin, colour in ((_PAPER_M, (40.0, 40.0, 45.0)), (0.04, (225.0, 232.0, 235.0))):
        mx, my = margin * ppm_x, margin * ppm_y
        top_left = (_fixed(x - mx), _fixed(y - my))
        bottom_right = (_fixed(x + w + mx), _fixed(y + h + my * 1.5))
        cv2.rectangle(image, top_left, bottom_right, colour, -1, cv2.LINE_AA, _SHIFT)
