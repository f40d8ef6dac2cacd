"""The room and people as solids the simulated depth camera casts its rays at.

World frame as in depth.py: origin at the head's pan/tilt centre, x forward, y left,
z up. Every solid answers, for a block of rays from the origin (3 x ...: the planes of
their x, y and z, float32, any length), the ray parameter of its nearest hit (inf for
a miss), so a pixel's depth along its
camera-frame ray (x, y, 1) is the parameter itself. The room is the inside of a box
(walls, floor, ceiling); a person is an ellipsoid head centred on the face's 3D
position, a neck, a torso and two legs down to the floor, all vertical elliptic
cylinders turned to face the head. A poster is part of its wall, so it has no solid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Adult sizes (metres): the head a little larger than the face box (0.16 x 0.21), the
# shoulders where the colour camera draws them, 0.23-0.26 m below the face's centre.
HEAD_RADII_M = (0.10, 0.08, 0.12)  # front-back, side to side, up
NECK_RADIUS_M = 0.055
SHOULDERS_BELOW_FACE_M = 0.24
TORSO_RADII_M = (0.12, 0.21)  # front-back, side to side
LEG_RADIUS_M = 0.075
LEG_APART_M = 0.2  # between the legs' axes
HIPS_SHARE = 0.48  # hips above the floor as a share of the height


def room_rng(seed: int) -> np.random.Generator:
    """The random stream a seed's room is drawn and painted from."""
    return np.random.default_rng([seed, 0x9A7])


@dataclass(frozen=True)
class Room:
    """The room's box around the head: walls at these distances in front, behind, to
    the left and right, the floor `floor_below_m` under the head and the ceiling
    `ceiling_m` above the floor."""

    front_m: float
    back_m: float
    left_m: float
    right_m: float
    floor_below_m: float
    ceiling_m: float

    @classmethod
    def of_seed(cls, seed: int) -> Room:
        """The room hardware.sim.panorama.make_panorama(seed) paints."""
        return cls.draw(room_rng(seed))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Room:
        """A room (the head off-centre in it, at the height of a table top): the first
        draws of the room's painter, which then paints its walls from the same stream."""
        front, back = rng.uniform(3.0, 4.5), rng.uniform(2.2, 3.5)
        left, right = rng.uniform(2.2, 3.5), rng.uniform(2.2, 3.5)
        eye, ceiling = rng.uniform(1.1, 1.3), rng.uniform(2.5, 2.9)
        return cls(front, back, left, right, eye, ceiling)

    @property
    def floor_z(self) -> float:
        return -self.floor_below_m

    def hit(self, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where each ray leaves the box (every ray does: the head is inside it), and
        whether that is on the floor."""
        x, y, z = rays
        ceiling = self.ceiling_m - self.floor_below_m
        f = rays.dtype.type
        # distance to the plane the ray heads for over |component| (inf for a zero one)
        with np.errstate(divide="ignore"):
            walls = np.where(x > 0, f(self.front_m), f(self.back_m)) / np.abs(x)
            across = np.where(y > 0, f(self.left_m), f(self.right_m)) / np.abs(y)
            level = np.where(z < 0, f(self.floor_below_m), f(ceiling)) / np.abs(z)
        np.minimum(walls, across, out=walls)
        floor = (z < 0) & (level < walls)
        return np.minimum(walls, level, out=walls), floor


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid with axes `radii` along the directions `axes` (rows, orthonormal)."""

    centre: np.ndarray
    radii: tuple[float, float, float]
    axes: np.ndarray

    def hit(self, rays: np.ndarray) -> np.ndarray:
        # in the frame where the ellipsoid is the unit sphere: |s d - c| = 1
        to_unit = self.axes / np.asarray(self.radii)[:, None]
        d = np.tensordot(to_unit.astype(rays.dtype), rays, 1)
        c = to_unit @ self.centre
        a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        b = d[0] * _f(c[0]) + d[1] * _f(c[1]) + d[2] * _f(c[2])
        return _nearest_root(a, b, float(c @ c) - 1.0)

    def corners(self) -> np.ndarray:
        """The 8 corners of a box around it (world frame)."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        return self.centre + (signs * self.radii) @ self.axes


@dataclass(frozen=True)
class Cylinder:
    """A vertical elliptic cylinder from z0 to z1, radii (along `facing`, across it),
    `facing` a horizontal unit vector (x, y)."""

    centre: tuple[float, float]
    radii: tuple[float, float]
    facing: tuple[float, float]
    z0: float
    z1: float

    def hit(self, rays: np.ndarray) -> np.ndarray:
        # horizontally, in the frame where the ellipse is the unit circle: |s d - c| = 1
        fx, fy = self.facing
        m = np.array([[fx, fy], [-fy, fx]]) / np.asarray(self.radii)[:, None]
        x, y, z = rays
        d0 = _f(m[0, 0]) * x + _f(m[0, 1]) * y
        d1 = _f(m[1, 0]) * x + _f(m[1, 1]) * y
        c0, c1 = m @ self.centre
        s = _nearest_root(d0 * d0 + d1 * d1, d0 * _f(c0) + d1 * _f(c1), c0 * c0 + c1 * c1 - 1.0)
        height = s * z
        s[~((height >= self.z0) & (height <= self.z1))] = np.inf
        # a ray from the head enters through the cap facing it, if the head is not level
        # with the cylinder (then only through the side)
        cap = self.z1 if self.z1 < 0 else self.z0 if self.z0 > 0 else None
        if cap is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                at = _f(cap) / z
            q0, q1 = at * d0 - _f(c0), at * d1 - _f(c1)
            np.minimum(s, at, out=s, where=(at > 0) & (q0 * q0 + q1 * q1 <= 1.0))
        return s

    def corners(self) -> np.ndarray:
        r = max(self.radii)
        x, y = self.centre
        return np.array(
            [
                [x + i * r, y + j * r, z]
                for i in (-1, 1)
                for j in (-1, 1)
                for z in (self.z0, self.z1)
            ]
        )


def _nearest_root(a: np.ndarray, b: np.ndarray, c: float) -> np.ndarray:
    """The smaller positive s of a s^2 - 2 b s + c = 0 (inf where there is none): the
    entry of a ray from outside the unit shape."""
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (b - np.sqrt(b * b - a * c)) / a
    s[~(s > 0)] = np.inf  # NaN where the ray misses
    return s


_f = np.float32  # the rays' type: float64 scalars would make every product float64


@dataclass(frozen=True)
class Body:
    """A person's solids at one moment, with the height they stand to above the floor
    and the colour of each solid (RGB)."""

    solids: tuple[Ellipsoid | Cylinder, ...]
    colours: tuple[tuple[int, int, int], ...]
    height_m: float


SKIN_RGB = (205, 160, 135)


def body(face: np.ndarray, floor_z: float, clothing_rgb: tuple[int, int, int]) -> Body:
    """The person whose face's centre is at `face` (world frame), standing on the floor
    at height floor_z, its body turned to the head (also while the person's face is turned
    away: World's people turn only their heads, as far as the camera shows)."""
    fx, fy, fz = (float(c) for c in face)
    across = math.hypot(fx, fy)
    facing = (-fx / across, -fy / across) if across > 0 else (1.0, 0.0)
    side = (-facing[1], facing[0])
    height = fz + HEAD_RADII_M[2] - floor_z
    hips = floor_z + HIPS_SHARE * height
    shoulders = fz - SHOULDERS_BELOW_FACE_M
    head_axes = np.array([[facing[0], facing[1], 0.0], [side[0], side[1], 0.0], [0, 0, 1.0]])
    trousers = tuple(int(0.6 * c) for c in clothing_rgb)
    parts = [
        (Ellipsoid(np.array([fx, fy, fz]), HEAD_RADII_M, head_axes), SKIN_RGB),
        (Cylinder((fx, fy), (NECK_RADIUS_M,) * 2, facing, shoulders - 0.02, fz), SKIN_RGB),
        (Cylinder((fx, fy), TORSO_RADII_M, facing, hips, shoulders), clothing_rgb),
    ]
    for sign in (-1, 1):
        centre = (fx + sign * side[0] * LEG_APART_M / 2, fy + sign * side[1] * LEG_APART_M / 2)
        leg = Cylinder(centre, (LEG_RADIUS_M,) * 2, facing, floor_z, hips + 0.05)
        parts.append((leg, trousers))
    # a person crouching below the head's reach of these proportions loses what has no height
    parts = [(s, c) for s, c in parts if not isinstance(s, Cylinder) or s.z1 > s.z0]
    return Body(tuple(s for s, _ in parts), tuple(c for _, c in parts), height)
