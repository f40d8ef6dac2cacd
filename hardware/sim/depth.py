"""The simulated depth camera: a table with objects in front of the head, seen as a Kinect would.

World frame: origin at the head's pan/tilt centre, x forward (pan 0), y to the
head's left, z up; the table top lies `table_below_m` under the head. Each frame
casts one ray per pixel at the table (an exact plane) and splats the objects'
surface samples into a z-buffer (one pixel wide, so neighbouring splats close
the gaps between samples), then adds the Kinect's depth noise
(sigma = 1.2 mm + 1.9 mm (z - 0.4 m)^2, Nguyen et al. 2012).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from geometry import Pinhole
from hardware.depth_protocol import DepthFrame
from hardware.protocols import DeviceError, HeadPose


@dataclass(frozen=True, eq=False)
class TableObject:
    """An object standing on the table: surface samples (N x 3, metres, its own frame with
    z up from its base) and their unit normals (N x 3: the colour camera shades with them),
    where it stands (x forward, y left of the head) and its colour."""

    label: str
    surface: np.ndarray
    normals: np.ndarray
    x: float
    y: float
    yaw_deg: float = 0.0
    rgb: tuple[int, int, int] = (200, 60, 50)


@dataclass(frozen=True)
class TableScene:
    """The table (a rectangle in front of the head) and what stands on it."""

    objects: tuple[TableObject, ...] = ()
    table_below_m: float = 0.35
    near_m: float = 0.25
    far_m: float = 1.4
    half_width_m: float = 0.8
    table_rgb: tuple[int, int, int] = (150, 120, 90)

    def covers(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether points (x forward, y left) of the table's plane lie on the table top."""
        return (x >= self.near_m) & (x <= self.far_m) & (np.abs(y) <= self.half_width_m)

    def placed(self, obj: TableObject) -> np.ndarray:
        """The object's surface samples in the world frame, standing where it stands."""
        return obj.surface @ _turn(obj.yaw_deg).T + [obj.x, obj.y, -self.table_below_m]

    def placed_normals(self, obj: TableObject) -> np.ndarray:
        """The object's surface normals in the world frame, turned as it stands."""
        return obj.normals @ _turn(obj.yaw_deg).T


def _turn(yaw_deg: float) -> np.ndarray:
    """Rotation by yaw_deg about the vertical."""
    a = math.radians(yaw_deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def head_rotation(pose: HeadPose) -> np.ndarray:
    """World-to-camera rotation (rows: right, down, forward) for a head pose."""
    p, t = math.radians(pose.pan), math.radians(pose.tilt)
    forward = np.array([math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)])
    right = np.array([math.sin(p), -math.cos(p), 0.0])
    return np.stack([right, np.cross(forward, right), forward])


class SimulatedDepthCamera:
    """A DepthCamera looking from the simulated head's pose at a TableScene."""

    def __init__(
        self,
        scene: TableScene,
        pose: Callable[[], HeadPose],
        now: Callable[[], float] = lambda: 0.0,
        intrinsics: Pinhole | None = None,
        noise: bool = True,
        seed: int = 0,
        name: str = "simulated depth camera",
    ):
        self.scene = scene
        self.pose = pose
        self.now = now
        self.intrinsics = intrinsics or Pinhole()
        self.noise = noise
        self.name = name
        self._rng = np.random.default_rng(seed)
        self._open = False
        self._count = 0
        k = self.intrinsics
        u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
        self._rays = np.stack([*k.rays(u, v), np.ones(u.shape)], axis=-1)
        self._world = [scene.placed(o) for o in scene.objects]

    def open(self) -> None:
        self._open = True

    def close(self) -> None:
        self._open = False

    def read(self) -> DepthFrame:
        if not self._open:
            raise DeviceError(self.name, "read before open()")
        k, scene = self.intrinsics, self.scene
        rotation = head_rotation(self.pose())
        depth = np.full((k.height, k.width), np.inf)
        colour = np.zeros((k.height, k.width, 3), dtype=np.uint8)
        # the table: where each pixel's ray meets the plane z = -table_below_m
        world_rays = self._rays @ rotation  # camera -> world: R^T r
        with np.errstate(divide="ignore", invalid="ignore"):
            s = -scene.table_below_m / world_rays[..., 2]
        hit = world_rays * s[..., None]
        on_table = (s > 0) & scene.covers(hit[..., 0], hit[..., 1])
        depth[on_table] = s[on_table]
        colour[on_table] = scene.table_rgb
        for obj, points in zip(scene.objects, self._world, strict=True):
            self._splat(points @ rotation.T, obj.rgb, depth, colour)
        seen = np.isfinite(depth)
        if self.noise:
            sigma = 0.0012 + 0.0019 * (depth[seen] - 0.4) ** 2
            depth[seen] += self._rng.normal(0.0, 1.0, seen.sum()) * sigma
        points = np.full((k.height, k.width, 3), np.nan, dtype=np.float32)
        points[seen] = self._rays[seen] * depth[seen][:, None]
        colour[~seen] = 0
        self._count += 1
        return DepthFrame(self.now(), points, colour, self._count)

    def _splat(
        self, cam: np.ndarray, rgb: Sequence[int], depth: np.ndarray, colour: np.ndarray
    ) -> None:
        from scipy.ndimage import minimum_filter

        k = self.intrinsics
        z = cam[:, 2]
        front = z > 0.1
        cam, z = cam[front], z[front]
        u, v = (np.floor(c + 0.5).astype(np.int64) for c in k.project(cam))
        inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        if not inside.any():
            return
        near = np.full(depth.shape, np.inf)
        np.minimum.at(near, (v[inside], u[inside]), z[inside])
        near = minimum_filter(near, size=3)
        # depth along the pixel's own ray: the splat's z is the camera-frame z
        closer = near < depth
        depth[closer] = near[closer]
        colour[closer] = rgb
