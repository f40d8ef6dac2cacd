"""Depth-camera views of meshes: what a Kinect-class sensor would see of an object on a table.

Rendering splats dense surface samples into a z-buffer (no OpenGL needed): a
sample is seen when nothing in its 3x3 pixel neighbourhood lies more than a
tolerance in front of it, and each pixel keeps its nearest sample, as a depth
camera measures one depth per pixel. Depth noise follows the Kinect's axial
model (Nguyen, Izadi & Lovell 2012: sigma = 1.2 mm + 1.9 mm (z - 0.4 m)^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry import Pinhole
from perception.meshes import Mesh
from perception.pointcloud import Cloud


@dataclass(frozen=True)
class ViewSettings:
    """Where training views are taken from: the upper hemisphere at tabletop distance."""

    views: int = 40
    distance_m: tuple[float, float] = (0.6, 0.9)
    elevation_deg: tuple[float, float] = (15.0, 70.0)
    surface_samples: int = 120_000
    noise: bool = True
    table_cut_m: float = 0.006  # plane removal takes the object's lowest millimetres too
    poses: str = "likeliest"  # a mesh's resting pose: "likeliest", or "sampled" per view
    seed: int = 0

    def __post_init__(self) -> None:
        if self.poses not in ("likeliest", "sampled"):
            raise ValueError(f"view poses must be 'likeliest' or 'sampled', not {self.poses!r}")


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """World-to-camera rotation (rows: right, down, forward) for a camera at `eye` on `target`.

    World z is up; the camera frame is the depth sensor's (x right, y down, z forward).
    """
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:  # looking straight down
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward])


def sample_surface(mesh: Mesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """`count` points spread uniformly over the mesh's triangles (by area)."""
    return sample_oriented_surface(mesh, count, rng)[0]


def sample_oriented_surface(
    mesh: Mesh, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(points, unit normals): `count` points spread uniformly over the mesh's triangles
    (by area), each with the normal of its triangle (for shading a rendered view)."""
    corners = mesh.vertices[mesh.faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = np.linalg.norm(cross, axis=1)
    if area.sum() <= 0:
        raise ValueError(f"mesh {mesh.name or '?'} has no surface area")
    face = rng.choice(len(area), size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    c = corners[face]
    points = c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0])
    return points, cross[face] / area[face, None]


def splat_depth(
    points_cam: np.ndarray, intrinsics: Pinhole, tolerance_m: float = 0.01
) -> np.ndarray:
    """Per pixel (H x W) the index of the sample the camera sees there, -1 where none.

    A pixel's nearest sample is hidden when a neighbouring pixel holds something
    more than `tolerance_m` nearer: that closes the gaps between splats through
    which a back face would otherwise show.
    """
    from scipy.ndimage import minimum_filter

    k = intrinsics
    owner = np.full((k.height, k.width), -1)
    z = points_cam[:, 2]
    index = np.flatnonzero(z > 0.05)
    u, v = (np.floor(c + 0.5).astype(np.int64) for c in k.project(points_cam[index]))
    inside = (u >= 0) & (u < k.width) & (v >= 0) & (v < k.height)
    index, u, v = index[inside], u[inside], v[inside]
    if len(index) == 0:
        return owner
    # work in the bounding box of the splats: most of the image is empty
    u0, v0 = u.min(), v.min()
    w, h = u.max() - u0 + 1, v.max() - v0 + 1
    pixel = (v - v0) * w + (u - u0)
    order = np.argsort(pixel + np.minimum(z[index], 99.0) / 100.0)  # by pixel, then depth
    pixel, index = pixel[order], index[order]
    first = np.ones(len(pixel), dtype=bool)
    first[1:] = pixel[1:] != pixel[:-1]
    pixel, index = pixel[first], index[first]
    depth = np.full(w * h, np.inf)
    depth[pixel] = z[index]
    nearest = minimum_filter(depth.reshape(h, w), size=3, mode="nearest").ravel()
    seen = z[index] <= nearest[pixel] + tolerance_m
    local = np.full(w * h, -1)
    local[pixel[seen]] = index[seen]
    owner[v0 : v0 + h, u0 : u0 + w] = local.reshape(h, w)
    return owner


def kinect_noise(points_cam: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Points moved along their viewing rays by the Kinect's depth-dependent axial noise."""
    z = points_cam[:, 2]
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2
    noisy = z + rng.normal(0.0, 1.0, len(z)) * sigma
    return points_cam * (noisy / z)[:, None]


def render_views(
    mesh: Mesh, settings: ViewSettings | None = None, intrinsics: Pinhole | None = None
) -> list[Cloud]:
    """Partial clouds (camera frame, metres) of a mesh in resting pose (standing on z = 0).

    Viewpoints are spread evenly over azimuth (golden-angle steps) and elevation in
    the upper hemisphere, each at a random tabletop distance.
    """
    settings = settings or ViewSettings()
    intrinsics = intrinsics or Pinhole()
    rng = np.random.default_rng(settings.seed)
    surface = sample_surface(mesh, settings.surface_samples, rng)
    # flat objects (a knife lying down) keep their upper three quarters at least
    cut = min(settings.table_cut_m, 0.25 * np.ptp(surface[:, 2]))
    surface = surface[surface[:, 2] >= cut]
    centre = np.array([0.0, 0.0, (surface[:, 2].max() if len(surface) else 0.0) / 2])
    lo, hi = np.radians(settings.elevation_deg)
    phase = rng.uniform(0, 2 * np.pi)
    clouds = []
    for j in range(settings.views):
        azimuth = phase + j * np.pi * (3 - np.sqrt(5))
        elevation = lo + (hi - lo) * ((j + 0.5) / settings.views)
        distance = rng.uniform(*settings.distance_m)
        direction = np.array(
            [
                np.cos(elevation) * np.cos(azimuth),
                np.cos(elevation) * np.sin(azimuth),
                np.sin(elevation),
            ]
        )
        eye = centre + distance * direction
        rotation = look_at(eye, centre)
        cam = (surface - eye) @ rotation.T
        owner = splat_depth(cam, intrinsics)
        seen = cam[owner[owner >= 0]]
        if settings.noise:
            seen = kinect_noise(seen, rng)
        clouds.append(Cloud(seen.astype(np.float32)))
    return clouds
