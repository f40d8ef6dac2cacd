"""Faces fused with bodies: a face is one to follow only when it lies on a person's head.

Starke et al.'s fusion (alg. III.3) ties a face to the person cluster under it; the
thesis ran its cascade only inside head regions found in depth. Here the people of one
depth frame (perception/people_depth.py `detect_people`) give head regions in the
colour image, and a face box passes when its centre lies in a head region grown by
`margin` (the person moves between depth frames) and the depth measured behind the
face's middle is that head's, within `depth_tolerance_m`. A face on a poster, a picture
or a screen has no body under it, or lies at the wall's depth behind a person's head,
and does not pass.

The depth camera is registered to the colour camera (the same centre and rotation, each
with its own intrinsics), so the depth frame's camera-frame points project straight into
the colour image through the colour camera's Pinhole: no depth intrinsics are needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry import Pinhole
from perception.geometry import Box
from perception.people_depth import GroundPrior, PeopleSettings, Person, detect_people
from perception.pointcloud import Cloud, CloudError


@dataclass(frozen=True)
class HeadRegion:
    """Where a person's head is in the colour image, and how far (its points' mean z, m)."""

    box: Box
    depth_m: float


@dataclass(frozen=True)
class BodySettings:
    margin: float = 0.5  # a head region grows by this share of its size each way
    depth_tolerance_m: float = 0.3  # a face's depth within this of its head's
    stride: int = 3  # every stride-th depth point is kept to measure a face's depth


class FaceBody:
    """The head regions of the last depth frame, and whether a face box lies on one."""

    def __init__(
        self,
        colour: Pinhole,
        settings: BodySettings | None = None,
        people: PeopleSettings | None = None,
    ):
        self.colour = colour
        self.settings = settings or BodySettings()
        self.people = people
        self.people_: tuple[Person, ...] = ()
        self.regions_: tuple[HeadRegion, ...] = ()  # one per person of people_
        self._u = self._v = self._z = np.empty(0, np.float32)

    def update(self, points: np.ndarray, prior: GroundPrior | None = None) -> None:
        """Take a depth frame (H x W x 3 camera-frame points in metres, NaN where nothing
        was measured), the floor expected where `prior` says (from the head's pose).
        CloudError, naming what is wrong, for a frame that is not such a grid or has no
        measured point; the regions of the last good frame are then dropped, so nothing
        stale is trusted.

        People are found by depth alone (people_depth's rule without colour): HOG wants
        the colour camera's view of the body, which the depth frame's own colours are not
        (the simulated camera's are flat shades, on which HOG turns every person down)."""
        self.people_, self.regions_ = (), ()
        self._u = self._v = self._z = np.empty(0, np.float32)
        points = np.asarray(points)
        if points.ndim != 3 or points.shape[2] != 3 or min(points.shape[:2]) < 2:
            raise CloudError(
                f"a depth frame must be a grid of H x W x 3 points; this one is {points.shape}"
            )
        h, w = points.shape[:2]
        cloud = Cloud(points.reshape(-1, 3), None, width=w, height=h)
        scene = detect_people(cloud, prior, self.people)  # CloudError: no measured point
        heads = [(p, r) for p in scene.people if (r := self.region(p.head_centre))]
        self.people_ = tuple(p for p, _ in heads)
        self.regions_ = tuple(r for _, r in heads)
        s = self.settings.stride
        sample = points[::s, ::s].reshape(-1, 3)
        sample = sample[np.isfinite(sample[:, 2]) & (sample[:, 2] > 0)]
        self._u, self._v = self.colour.project(sample)
        self._z = sample[:, 2]

    def on_body(self, box: Box) -> bool:
        """Whether a face box of the colour image (at the depth frame's head pose) lies on
        one of the frame's heads, at that head's depth."""
        return self.head_of(box) is not None

    def head_of(self, box: Box) -> int | None:
        """The index (in people_ and regions_) of the head a face box lies on, at that
        head's depth; None when it lies on none."""
        cx, cy = box.center
        z = None
        for i, region in enumerate(self.regions_):
            if region.box.scaled(1.0 + 2.0 * self.settings.margin).contains(cx, cy):
                z = self.depth_at(box) if z is None else z
                if z is not None and abs(z - region.depth_m) <= self.settings.depth_tolerance_m:
                    return i
        return None

    def depth_at(self, box: Box) -> float | None:
        """The median depth measured behind the middle half of a colour-image box (None
        when nothing was measured there)."""
        middle = box.scaled(0.5)
        inside = (
            (self._u >= middle.x1)
            & (self._u <= middle.x2)
            & (self._v >= middle.y1)
            & (self._v <= middle.y2)
        )
        return float(np.median(self._z[inside])) if inside.any() else None

    def region(self, centre: tuple[float, float, float]) -> HeadRegion | None:
        """The head about `centre` (camera frame) in the colour image: a square as wide
        as a head (people_depth's head_m), or None behind the camera."""
        x, y, z = centre
        if z <= 0:
            return None
        head_m = (self.people or PeopleSettings()).head_m
        (u,), (v,) = self.colour.project(np.array([[x, y, z]]))
        half_w, half_h = head_m / 2 * self.colour.fx / z, head_m / 2 * self.colour.fy / z
        u, v = float(u), float(v)
        return HeadRegion(Box(u - half_w, v - half_h, u + half_w, v + half_h), float(z))
