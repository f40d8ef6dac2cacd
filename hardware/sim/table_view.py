"""The table and its objects as the colour camera on the head sees them.

Registered with the simulated depth camera: the same TableScene, the same head
rotation (depth.head_rotation), both sensors at the pan/tilt centre, each projecting
with its own intrinsics. The table top is a plane: within the box of its corners'
image, a pixel's ray meets it on the table where four functions linear in the pixel
are positive (the depth camera's own test, per ray), its depth is 1 / (a linear
function) and its colour a homography of a texture made once. An object is its
surface samples splatted into a z-buffer, each pixel taking the nearest sample of its
3 x 3 neighbourhood, as the depth camera does, which closes the gaps between samples;
only the parts of an object (4 cm cells) that are in view are projected. One point light
above the table shades both: the table by distance and incidence, each object sample
by its normal (the light is fixed in the world, so the samples' colours are worked
out once). A view is kept while the head does not move, and none is made while the
table and every object lie outside the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from geometry import Pinhole
from hardware.protocols import HeadPose
from hardware.sim.depth import TableObject, TableScene, head_rotation

LIGHT_M = np.array([0.6, 0.25, 0.9])  # world frame: above the table, a little to the left
AMBIENT = 0.4  # the share of light that reaches every surface
TEXEL_M = 0.005  # the table texture holds only smooth shading: coarse is enough
_NEAR_Z_M = 0.01  # nothing nearer the camera than this is drawn
_INDEX_BITS = 20  # a z-buffer key is the sample's depth (0.1 mm) above its index
_NO_SAMPLE = np.iinfo(np.int64).max  # the key of a pixel no sample falls on
_COARSE = 4  # the table's shading is looked up on pixels this many times larger
_CELL_M = 0.04  # an object's samples, in cubes of this size, each culled on its own


class TableLayer:
    """What the table and its objects cover of an image, from pixel (top, left) on: each
    pixel's range (metres from the head; inf where neither is seen) and BGR colour."""

    def __init__(self, top: int, left: int, range_m: np.ndarray, bgr: np.ndarray):
        self.top, self.left = top, left
        self.range_m, self.bgr = range_m, bgr
        seen = np.isfinite(range_m)
        self._seen = seen.view(np.uint8)
        self._nearest = float(np.min(range_m, where=seen, initial=math.inf))
        self._farthest = float(np.max(range_m, where=seen, initial=-math.inf))

    def paint(self, image: np.ndarray, near_m: float, far_m: float) -> None:
        """Draw onto `image` the pixels whose range lies in [near_m, far_m)."""
        if near_m > self._farthest or far_m <= self._nearest:
            return
        if near_m <= self._nearest and far_m > self._farthest:
            show = self._seen
        else:
            show = ((self.range_m >= near_m) & (self.range_m < far_m)).view(np.uint8)
        h, w = self.range_m.shape
        cv2.copyTo(self.bgr, show, image[self.top : self.top + h, self.left : self.left + w])


class TableView:
    """Renders a TableScene through a camera on the head (`camera.cx` counts from the left
    edge: its pixel u spans [u, u + 1), as the simulated colour camera's do)."""

    def __init__(self, scene: TableScene, camera: Pinhole):
        self.scene = scene
        self.camera = camera
        x, y = camera.rays(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
        self._ray_length = np.sqrt(x[None, :] ** 2 + y[:, None] ** 2 + 1.0).astype(np.float32)
        # pixel (u, v) -> its ray (x, y, 1) in the camera frame
        self._from_pixel = np.array(
            [[1 / camera.fx, 0, (0.5 - camera.cx) / camera.fx],
             [0, 1 / camera.fy, (0.5 - camera.cy) / camera.fy],
             [0, 0, 1]]
        )  # fmt: skip
        self._texture, self._to_texel = _table_texture(scene)
        self._objects = [_shaded(scene, obj) for obj in scene.objects]
        # every object's cells at once: culling them one by one costs more than it saves
        self._cell_corners = np.concatenate(
            [obj.corners for obj in self._objects] or [np.zeros((0, 8, 3))]
        )
        self._first_cell = np.cumsum([0] + [len(obj.corners) for obj in self._objects])
        self._pose: HeadPose | None = None
        self._layer: TableLayer | None = None

    def layer(self, pose: HeadPose) -> TableLayer | None:
        """The table and objects seen from `pose`; None when none of them is in the image."""
        if pose != self._pose:
            self._layer = self._render(head_rotation(pose))
            self._pose = pose
        return self._layer

    def _render(self, rotation: np.ndarray) -> TableLayer | None:
        outline = _clip_front(self._table_corners() @ rotation.T)
        table = None
        if len(outline) >= 3:
            box, in_view = self._boxes(outline[None])
            table = tuple(box[0]) if in_view[0] else None
        cell_boxes, cell_in_view = self._boxes(self._cell_corners @ rotation.T)
        splats = [
            self._splat(obj, rotation, cell_boxes[first:last], cell_in_view[first:last])
            for obj, first, last in zip(
                self._objects, self._first_cell[:-1], self._first_cell[1:], strict=True
            )
        ]
        boxes = [box for box in [table, *(s[0] for s in splats if s)] if box]
        if not boxes:
            return None
        top, left = min(b[0] for b in boxes), min(b[1] for b in boxes)
        bottom, right = max(b[2] for b in boxes), max(b[3] for b in boxes)
        depth = np.full((bottom - top, right - left), np.inf, np.float32)
        bgr = np.zeros((bottom - top, right - left, 3), np.uint8)
        if table:
            t, l_, b, r = table
            region = (slice(t - top, b - top), slice(l_ - left, r - left))
            self._draw_table(rotation, (t, l_), depth[region], bgr[region])
        for splat in splats:
            if splat:
                (t, l_, b, r), z, colour = splat
                region = (slice(t - top, b - top), slice(l_ - left, r - left))
                closer = z < depth[region]
                depth[region][closer] = z[closer]
                cv2.copyTo(colour, closer.view(np.uint8), bgr[region])
        # range, not depth along the axis: people are placed by their distance
        return TableLayer(top, left, depth * self._ray_length[top:bottom, left:right], bgr)

    def _table_corners(self) -> np.ndarray:
        """The table top's corners in order round it (world frame)."""
        s = self.scene
        x, y, z = (s.near_m, s.far_m), s.half_width_m, -s.table_below_m
        return np.array([[x[0], -y, z], [x[0], y, z], [x[1], y, z], [x[1], -y, z]])

    def _boxes(self, corners_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each set of corners (S x n x 3, camera frame) the pixel box (top, left,
        bottom, right) holding the image of what lies within them, a pixel wider all
        round, and whether that is in the image; the whole image for a set reaching
        behind the image plane, which has no such box."""
        k = self.camera
        count, n = corners_cam.shape[:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = (c.reshape(count, n) for c in k.project(corners_cam.reshape(-1, 3)))
            boxes = np.stack(
                [
                    np.clip(np.floor(v.min(axis=1)) - 1, 0, k.height),
                    np.clip(np.floor(u.min(axis=1)) - 1, 0, k.width),
                    np.clip(np.ceil(v.max(axis=1)) + 1, 0, k.height),
                    np.clip(np.ceil(u.max(axis=1)) + 1, 0, k.width),
                ],
                axis=1,
            )
        boxes[np.any(corners_cam[..., 2] < _NEAR_Z_M, axis=1)] = (0, 0, k.height, k.width)
        boxes = boxes.astype(int)
        return boxes, (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])

    def _draw_table(
        self,
        rotation: np.ndarray,
        origin: tuple[int, int],
        depth: np.ndarray,
        bgr: np.ndarray,
    ) -> None:
        """The table top into buffers of the image from pixel `origin` on."""
        top, left = origin
        h, w = depth.shape
        # buffer pixel (u, v) -> the world ray R^T (x, y, 1) through it
        to_world = rotation.T @ self._from_pixel @ [[1, 0, left], [0, 1, top], [0, 0, 1]]
        # The ray meets the plane z = -below at depth 1 / inverse, inverse = ray_z / -below,
        # at the point ray / inverse: with inverse > 0 each of the table's edges, like
        # near <= x, is a sign of a function linear in the pixel (x_ray - near inverse >= 0).
        s = self.scene
        inverse = to_world[2] / -s.table_below_m
        x, y = to_world[0], to_world[1]
        inside = [inverse, x - s.near_m * inverse, s.far_m * inverse - x]
        inside += [s.half_width_m * inverse - y, s.half_width_m * inverse + y]
        # each row meets the (convex) table in one run of columns, [first, last]
        rows = np.arange(h, dtype=float)
        first, last = np.zeros(h), np.full(h, w - 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            for a, b, c in inside:
                bound = -(b * rows + c) / a  # a u + b v + c >= 0 where u >= bound (a > 0)
                if a > 0:
                    first = np.maximum(first, np.ceil(bound))
                elif a < 0:
                    last = np.minimum(last, np.floor(bound))
                else:  # the same for the whole row
                    last[b * rows + c < 0] = -1.0
        u = np.arange(w, dtype=np.float32)[None, :]
        on = (u >= first[:, None].astype(np.float32)) & (u <= last[:, None].astype(np.float32))
        v = rows.astype(np.float32)[:, None]
        inverse = np.float32(inverse[0]) * u + np.float32(inverse[1]) * v + np.float32(inverse[2])
        with np.errstate(divide="ignore"):
            np.copyto(depth, 1.0 / inverse, where=on)
        # homogeneous table point (x, y, 1) ~ (-below x_w, -below y_w, z_w), then its texel;
        # the shading is smooth, so it is looked up at a quarter of the resolution
        to_plane = np.diag([-s.table_below_m, -s.table_below_m, 1.0]) @ to_world
        small = (-(-w // _COARSE), -(-h // _COARSE))
        coarse = [[_COARSE, 0, (_COARSE - 1) / 2], [0, _COARSE, (_COARSE - 1) / 2], [0, 0, 1]]
        colour = cv2.warpPerspective(
            self._texture,
            self._to_texel @ to_plane @ coarse,
            small,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        colour = cv2.resize(colour, (w, h), interpolation=cv2.INTER_LINEAR)
        cv2.copyTo(colour, on.view(np.uint8), bgr)

    def _splat(
        self, obj: _ShadedObject, rotation: np.ndarray, boxes: np.ndarray, in_view: np.ndarray
    ):
        """(box, depth, colour) of an object's nearest samples, or None when out of view;
        only its cells in view are projected (a level head sees the tops of tall objects)."""
        cells = np.flatnonzero(in_view)
        if len(cells) == 0:
            return None
        box = (*boxes[cells, :2].min(axis=0), *boxes[cells, 2:].max(axis=0))
        points, bgr = obj.points, obj.bgr
        if len(cells) < len(in_view):
            spans = [slice(obj.edges[c], obj.edges[c + 1]) for c in cells]
            points = np.concatenate([points[:, s] for s in spans], axis=1)
            bgr = np.concatenate([bgr[s] for s in spans])
        cam = (rotation.astype(np.float32) @ points).T  # N x 3, columns contiguous
        with np.errstate(divide="ignore", invalid="ignore"):
            u, v = self.camera.project(cam)
        t, l_, b, r = box
        front = cam[:, 2] > _NEAR_Z_M
        index = np.flatnonzero(front & (u >= l_) & (u < r) & (v >= t) & (v < b))
        if len(index) == 0:
            return None
        keys = np.full((b - t) * (r - l_), _NO_SAMPLE, np.int64)
        depth_key = np.rint(cam[index, 2] * 1e4).astype(np.int64)
        u, v = np.floor(u[index]).astype(np.int64), np.floor(v[index]).astype(np.int64)
        pixel = (v - t) * (r - l_) + (u - l_)
        np.minimum.at(keys, pixel, (depth_key << _INDEX_BITS) | index)
        nearest = _minimum_3x3(keys.reshape(b - t, r - l_))
        seen = nearest != _NO_SAMPLE
        sample = nearest[seen] & ((1 << _INDEX_BITS) - 1)
        depth = np.full(nearest.shape, np.inf, np.float32)
        depth[seen] = cam[sample, 2]
        colour = np.zeros((*nearest.shape, 3), np.uint8)
        colour[seen] = bgr[sample]
        return box, depth, colour


def _table_texture(scene: TableScene) -> tuple[np.ndarray, np.ndarray]:
    """The lit table top as a BGR image, and the map from table points (x, y, 1) to it."""
    rows = max(round((scene.far_m - scene.near_m) / TEXEL_M), 1)
    cols = max(round(2 * scene.half_width_m / TEXEL_M), 1)
    x = scene.near_m + (np.arange(rows) + 0.5) * (scene.far_m - scene.near_m) / rows
    y = scene.half_width_m - (np.arange(cols) + 0.5) * 2 * scene.half_width_m / cols
    light_above = LIGHT_M[2] + scene.table_below_m
    d2 = (x[:, None] - LIGHT_M[0]) ** 2 + (y[None, :] - LIGHT_M[1]) ** 2 + light_above**2
    # irradiance cos(incidence) / d^2 = H / d^3, 1 right under the light
    shade = AMBIENT + (1.0 - AMBIENT) * (light_above**2 / d2) ** 1.5
    texture = np.asarray(scene.table_rgb[::-1], float) * shade[..., None]
    # texel centres at whole numbers: column c at y = half_width - (c + 0.5) * step
    per_y, per_x = cols / (2 * scene.half_width_m), rows / (scene.far_m - scene.near_m)
    to_texel = np.array(
        [[0, -per_y, cols / 2 - 0.5],
         [per_x, 0, -per_x * scene.near_m - 0.5],
         [0, 0, 1]]
    )  # fmt: skip
    return np.clip(texture + 0.5, 0, 255).astype(np.uint8), to_texel


@dataclass(frozen=True, eq=False)
class _ShadedObject:
    """A table object ready to draw: its samples in the world, lit, cell by cell."""

    points: np.ndarray  # 3 x N float32, world frame
    bgr: np.ndarray  # N x 3 uint8, lit by LIGHT_M
    edges: np.ndarray  # cell i holds points[:, edges[i]:edges[i + 1]] ...
    corners: np.ndarray  # ... and corners[i] are the 8 corners of its bounding box


@lru_cache(maxsize=64)
def _shaded(scene: TableScene, obj: TableObject) -> _ShadedObject:
    """An object's samples in the world with their colours under the light (kept: the
    normals take a few tenths of a second)."""
    points = scene.placed(obj)
    if len(points) >= 1 << _INDEX_BITS:
        raise ValueError(f"{obj.label}: at most {(1 << _INDEX_BITS) - 1} surface samples")
    to_light = LIGHT_M - points
    to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
    # either side of a surface may face the light (the inside of a mug, a bowl)
    lit = np.abs(np.sum(scene.placed_normals(obj) * to_light, axis=1))
    shade = AMBIENT + (1.0 - AMBIENT) * lit
    bgr = np.asarray(obj.rgb[::-1], float) * shade[:, None]
    cells = np.floor(points / _CELL_M).astype(np.int64)
    cells -= cells.min(axis=0)
    # one key per cell, ordered as the cells' (x, y, z): a 1-D unique is fast
    keys = np.ravel_multi_index(cells.T, tuple(cells.max(axis=0) + 1))
    _, cell = np.unique(keys, return_inverse=True)
    order = np.argsort(cell.ravel(), kind="stable")
    points, bgr = points[order], bgr[order]
    edges = np.concatenate([[0], np.flatnonzero(np.diff(cell.ravel()[order])) + 1, [len(points)]])
    corners = [_box_corners(points[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    return _ShadedObject(
        np.ascontiguousarray(points.T, np.float32),
        np.clip(bgr + 0.5, 0, 255).astype(np.uint8),
        edges,
        np.array(corners).reshape(-1, 8, 3),
    )


def _box_corners(points: np.ndarray) -> np.ndarray:
    """The 8 corners of the points' axis-aligned bounding box."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def _minimum_3x3(keys: np.ndarray) -> np.ndarray:
    """Each key's minimum with its eight neighbours (exact in int64, which scipy.ndimage's
    filters, working in doubles, are not for keys past 2**53)."""
    h, w = keys.shape
    padded = np.full((h + 2, w + 2), _NO_SAMPLE, np.int64)
    padded[1:-1, 1:-1] = keys
    out = keys.copy()
    for dy in range(3):
        for dx in range(3):
            np.minimum(out, padded[dy : dy + h, dx : dx + w], out=out)
    return out


def _clip_front(polygon: np.ndarray) -> np.ndarray:
    """The part of a polygon (camera frame, corners in order) at least _NEAR_Z_M deep."""
    out = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        if a[2] >= _NEAR_Z_M:
            out.append(a)
        if (a[2] >= _NEAR_Z_M) != (b[2] >= _NEAR_Z_M):
            out.append(a + (_NEAR_Z_M - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out)
