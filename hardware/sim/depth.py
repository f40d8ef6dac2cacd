"""The simulated depth camera: the room, its people and a table with objects in front of
the head, seen as a Kinect would.

World frame: origin at the head's pan/tilt centre, x forward (pan 0), y to the
head's left, z up; the table top lies `table_below_m` under the head. Each frame
casts one ray per pixel at the room's box and at each person's solids (bodies.py;
only the pixels in a solid's projected bounding box), and at the table (an exact
plane), keeping the nearest hit; it splats the objects' surface samples into a
z-buffer (one pixel wide, so neighbouring splats close the gaps between samples),
returns nothing beyond MAX_RANGE_M, then adds the Kinect's depth noise
(sigma = 1.2 mm + 1.9 mm (z - 0.4 m)^2, Nguyen et al. 2012) to every pixel alike.
The colour camera looks from the same centre with the same rotation through its own
intrinsics, so the two are registered: a head's points project onto its face's box.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from geometry import Pinhole
from geometry.depth_noise import depth_sigma
from geometry.head_frame import head_rotation as rotation_of
from hardware.depth_protocol import DepthFrame
from hardware.protocols import DeviceError, HeadPose

if TYPE_CHECKING:  # world.py imports this module for TableScene
    from hardware.sim.world import World

# A Kinect's depth fades out past about 4.5 m (sigma is 3 cm there): no return beyond it.
MAX_RANGE_M = 4.5
WALL_RGB = (190, 185, 175)
FLOOR_RGB = (120, 105, 90)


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
    return rotation_of(pose.pan, pose.tilt)


class SimulatedDepthCamera:
    """A DepthCamera looking from the simulated head's pose at a TableScene (None: no
    table) and, once it has a world (a session's build hands it over), at the room and
    the people in it at the world's time."""

    def __init__(
        self,
        scene: TableScene | None,
        pose: Callable[[], HeadPose],
        now: Callable[[], float] = lambda: 0.0,
        intrinsics: Pinhole | None = None,
        noise: bool = True,
        seed: int = 0,
        name: str = "simulated depth camera",
        world: World | None = None,
        max_range_m: float = MAX_RANGE_M,
    ):
        self.scene = scene
        self.pose = pose
        self.now = now
        self.intrinsics = intrinsics or Pinhole()
        self.noise = noise
        self.name = name
        self.world = world
        self.max_range_m = max_range_m
        self._rng = np.random.default_rng(seed)
        self._open = False
        self._count = 0
        k = self.intrinsics
        u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
        self._rays = np.stack([*k.rays(u, v), np.ones(u.shape)], axis=-1).astype(np.float32)
        self._ray_planes = np.ascontiguousarray(np.moveaxis(self._rays, -1, 0))
        self._world = [scene.placed(o) for o in scene.objects] if scene else []

    def open(self) -> None:
        self._open = True

    def close(self) -> None:
        self._open = False

    def read(self) -> DepthFrame:
        if not self._open:
            raise DeviceError(self.name, "read before open()")
        k, scene = self.intrinsics, self.scene
        rotation = head_rotation(self.pose())
        depth = np.full((k.height, k.width), np.inf, np.float32)
        # what each pixel sees, as an index into the colours of what was drawn
        seen_as = np.zeros((k.height, k.width), np.uint8)
        palette: list[tuple[int, ...]] = [(0, 0, 0)]
        # camera -> world: R^T r, as planes of x, y and z
        world_rays = np.tensordot(rotation.T.astype(np.float32), self._ray_planes, 1)
        if self.world is not None:
            self._room_and_people(self.world, world_rays, rotation, depth, seen_as, palette)
        if scene is not None:
            # the table: where each pixel's ray meets the plane z = -table_below_m
            x, y, z = world_rays
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.float32(-scene.table_below_m) / z
                on_table = (s > 0) & (s < depth) & scene.covers(x * s, y * s)
            depth[on_table] = s[on_table]
            seen_as[on_table] = _label(palette, scene.table_rgb)
            for obj, points in zip(scene.objects, self._world, strict=True):
                self._splat(points @ rotation.T, _label(palette, obj.rgb), depth, seen_as)
        unseen = ~(depth <= self.max_range_m)
        depth[unseen] = np.nan
        seen_as[unseen] = 0
        if self.noise:
            depth += self._rng.standard_normal(depth.shape, np.float32) * depth_sigma(depth)
        colour = np.take(np.asarray(palette, np.uint8), seen_as, axis=0)
        self._count += 1
        return DepthFrame(self.now(), self._rays * depth[..., None], colour, self._count)

    def _room_and_people(
        self,
        world: World,
        world_rays: np.ndarray,
        rotation: np.ndarray,
        depth: np.ndarray,
        seen_as: np.ndarray,
        palette: list[tuple[int, ...]],
    ) -> None:
        """The room's walls and floor, then each person's solids where they are nearer."""
        depth[:], floor = world.room.hit(world_rays)
        seen_as[:] = _label(palette, WALL_RGB)
        seen_as[floor] = _label(palette, FLOOR_RGB)
        for person in world.people:
            body = world.body(person)
            if body is None:
                continue
            for solid, rgb in zip(body.solids, body.colours, strict=True):
                box = self._box(solid.corners() @ rotation.T)
                if box is None:
                    continue
                top, left, bottom, right = box
                s = solid.hit(world_rays[:, top:bottom, left:right])
                region = depth[top:bottom, left:right]
                closer = s < region
                region[closer] = s[closer]
                seen_as[top:bottom, left:right][closer] = _label(palette, rgb)

    def _box(self, corners: np.ndarray) -> tuple[int, int, int, int] | None:
        """The pixels (top, left, bottom, right) that can see what lies within these
        camera-frame corners: all of them when it reaches behind the image plane, None
        when it is wholly behind the camera or outside the image."""
        k = self.intrinsics
        z = corners[:, 2]
        if np.all(z <= 0.0):
            return None
        if np.any(z <= 0.05):
            return 0, 0, k.height, k.width
        u, v = k.project(corners)
        top, left = max(int(np.floor(v.min())), 0), max(int(np.floor(u.min())), 0)
        bottom = min(int(np.ceil(v.max())) + 1, k.height)
        right = min(int(np.ceil(u.max())) + 1, k.width)
        if bottom <= top or right <= left:
            return None
        return top, left, bottom, right

    def _splat(self, cam: np.ndarray, label: int, depth: np.ndarray, seen_as: np.ndarray) -> None:
        from scipy.ndimage import minimum_filter

        k = self.intrinsics
        z = cam[:, 2]
        front = z > 0.1
        cam, z = cam[front], z[front]
        u, v = (np.floor(c + 0.5).astype(np.int64) for c in k.project(cam))
        inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
        if not inside.any():
            return
        u, v, z = u[inside], v[inside], z[inside]
        # only the samples' box and a pixel round it can change
        top, left = max(v.min() - 1, 0), max(u.min() - 1, 0)
        box = np.s_[top : v.max() + 2, left : u.max() + 2]
        near = np.full(depth[box].shape, np.inf, np.float32)
        # flat indices and one dtype keep numpy's ufunc.at on its fast path (30x)
        np.minimum.at(near.reshape(-1), (v - top) * near.shape[1] + u - left, z.astype(np.float32))
        near = minimum_filter(near, size=3)
        # depth along the pixel's own ray: the splat's z is the camera-frame z
        closer = near < depth[box]
        depth[box][closer] = near[closer]
        seen_as[box][closer] = label


def _label(palette: list[tuple[int, ...]], rgb: tuple[int, ...]) -> int:
    """The index of colour rgb in the frame's palette, added if new (a uint8 label:
    surfaces of one colour share one)."""
    rgb = tuple(int(c) for c in rgb)
    if rgb not in palette:
        if len(palette) > 255:
            raise ValueError("more than 255 colours in one depth frame")
        palette.append(rgb)
    return palette.index(rgb)
