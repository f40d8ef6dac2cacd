"""Depth frames of simple rooms with people in them, ray-cast: for tests and the benchmark.

A room is a floor, optionally a back wall, and standing figures (a vertical cylinder for
legs and torso, a sphere for the head) or flat patches on the wall (posters). The sensor
stands `sensor_height_m` above the floor, pitched down by `tilt_deg`, and sees the room
through a `geometry.Pinhole`; depth gets a Kinect's axial noise
(geometry/depth_noise.py `depth_sigma`). The points come back in the sensor frame
(x right, y down, z forward) as an organised `Cloud`, with colours if asked for and
labels: k + 1 where figure k is seen, else 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry import Pinhole
from geometry.depth_noise import depth_sigma
from perception.pointcloud import Cloud

DEPTH_M = 0.25  # front to back of a body


@dataclass(frozen=True)
class Figure:
    """A standing person: x right of and z ahead of the sensor on the floor, their height,
    shoulder width and grey level in the colour image."""

    x: float
    z: float
    height_m: float = 1.75
    width_m: float = 0.45
    grey: int = 60


@dataclass(frozen=True)
class Room:
    figures: tuple[Figure, ...] = ()
    wall_z_m: float | None = 5.0  # a back wall facing the sensor, None for none
    floor: bool = True
    sensor_height_m: float = 1.2
    tilt_deg: float = 10.0  # pitched down
    posters: tuple[tuple[float, float, float, float], ...] = ()  # x, height, width, tall
    # solid blocks (an arm over a neighbour's shoulder, a chair): x, height above the floor,
    # z of their centre and their three sizes
    blocks: tuple[tuple[float, float, float, float, float, float], ...] = ()
    poster_depth_m: float = 0.0  # how far a poster stands out of the wall (0: flat on it)


def render(room: Room, camera: Pinhole | None = None, seed: int = 0, colors: bool = False) -> Cloud:
    """The organised cloud of `room` seen through `camera` (default a Kinect's)."""
    camera = camera or Pinhole()
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float64)
    x, y = camera.rays(u, v)
    ray = np.stack([x, y, np.ones_like(x)], axis=-1)  # sensor frame, z = 1
    pitch = np.radians(room.tilt_deg)
    # the level frame (y down from the sensor, z forward along the floor): undo the pitch
    c, s = np.cos(pitch), np.sin(pitch)
    level = np.stack(
        [ray[..., 0], c * ray[..., 1] + s * ray[..., 2], -s * ray[..., 1] + c * ray[..., 2]], -1
    )
    t = np.full(x.shape, np.inf)
    grey = np.full(x.shape, 200.0)
    if room.floor:
        hit = np.where(level[..., 1] > 1e-9, room.sensor_height_m / level[..., 1], np.inf)
        grey = np.where(hit < t, 150.0, grey)
        t = np.minimum(t, hit)
    if room.wall_z_m is not None:
        hit = np.where(level[..., 2] > 1e-9, room.wall_z_m / level[..., 2], np.inf)
        grey = np.where(hit < t, 200.0, grey)
        t = np.minimum(t, hit)
        for px, ph, pw, pt in room.posters:
            z_wall = room.wall_z_m - room.poster_depth_m
            hit = np.where(level[..., 2] > 1e-9, z_wall / level[..., 2], np.inf)
            at = level * hit[..., None]
            inside = (np.abs(at[..., 0] - px) < pw / 2) & (
                np.abs(room.sensor_height_m - at[..., 1] - ph) < pt / 2
            )
            hit = np.where(inside, hit, np.inf)
            grey = np.where(hit <= t, 40.0, grey)
            t = np.minimum(t, hit)
    label = np.zeros(x.shape, np.uint32)
    for k, figure in enumerate(room.figures):
        body_top = figure.height_m - 0.22
        hit = _cylinder(
            level, figure.x, figure.z, figure.width_m / 2, room.sensor_height_m, body_top
        )
        centre = np.array([figure.x, room.sensor_height_m - figure.height_m + 0.11, figure.z])
        hit = np.minimum(hit, _sphere(level, centre, 0.11))
        grey = np.where(hit < t, float(figure.grey), grey)
        label = np.where(hit < t, k + 1, label)
        t = np.minimum(t, hit)
    for bx, bh, bz, sx, sh, sz in room.blocks:
        centre = np.array([bx, room.sensor_height_m - bh, bz])
        hit = _block(level, centre, np.array([sx, sh, sz]) / 2)
        grey = np.where(hit < t, 90.0, grey)
        label = np.where(hit < t, 0, label)
        t = np.minimum(t, hit)
    z = t  # along the sensor's ray of z = 1: t is the depth
    finite = np.isfinite(z)
    sigma = depth_sigma(np.where(finite, z, 0))
    z = np.where(finite, z + rng.normal(0, 1, z.shape) * sigma, np.nan)
    points = (ray * z[..., None]).reshape(-1, 3)
    rgb = None
    if colors:
        noise = rng.normal(0, 8, grey.shape)
        rgb = np.clip(grey + noise, 0, 255).astype(np.uint8).reshape(-1, 1).repeat(3, axis=1)
    return Cloud(
        points.astype(np.float32), rgb, label.ravel(), width=camera.width, height=camera.height
    )


def _cylinder(
    ray: np.ndarray, x: float, z: float, half_width: float, sensor_height: float, top: float
) -> np.ndarray:
    """Nearest hit of each ray (level frame) on a vertical elliptic cylinder (a body: as wide
    as the shoulders, `DEPTH_M` deep) from the floor to `top`."""
    dx, dz = ray[..., 0] / half_width, ray[..., 2] / (DEPTH_M / 2)
    x, z = x / half_width, z / (DEPTH_M / 2)
    a = dx**2 + dz**2
    b = -2 * (dx * x + dz * z)
    c = x**2 + z**2 - 1
    disc = b**2 - 4 * a * c
    t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
    up = sensor_height - ray[..., 1] * t  # height above the floor of the hit
    return np.where((t > 0) & (up >= 0) & (up <= top), t, np.inf)


def _sphere(ray: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    b = -2 * (ray @ centre)
    a = (ray**2).sum(axis=-1)
    c = centre @ centre - radius**2
    disc = b**2 - 4 * a * c
    t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
    return np.where(t > 0, t, np.inf)


def _block(ray: np.ndarray, centre: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Nearest hit of each ray on an axis-aligned box (the slab method)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (centre - half) / ray
        b = (centre + half) / ray
    near = np.nanmax(np.minimum(a, b), axis=-1)
    far = np.nanmin(np.maximum(a, b), axis=-1)
    return np.where((near <= far) & (near > 0), near, np.inf)
