"""Tabletop segmentation: remove the supporting plane, cluster the rest, pick the object in front.

Thesis 5.2 used PCL's RANSAC plane fit and Euclidean clustering; objects that
touched each other came out as one cluster. Here each Euclidean cluster is cut
again along concave creases (LCCP's idea: where two convex objects meet, the
surface folds inwards) and strong colour edges, and the cut is kept only when it
leaves parts that are large enough to be objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from perception.pointcloud import Cloud, CloudError


@dataclass(frozen=True)
class SegmentSettings:
    """Thresholds in metres; the defaults suit a Kinect 0.5-1.5 m from a table."""

    voxel_m: float = 0.005  # clustering runs on voxel centres: fast and density-independent
    plane_threshold_m: float = 0.012
    plane_iterations: int = 300
    cluster_tolerance_m: float = 0.012
    min_object_points: int = 150
    max_object_extent_m: float = 0.6
    split_touching: bool = False  # measured: see benchmarks/bench_objects.py
    concave_deg: float = 20.0  # a crease folding inwards more than this separates objects
    colour_edge: float = 40.0  # RGB distance between neighbours that counts as an edge
    split_radius_m: float = 0.009
    normal_neighbours: int = 12
    seed: int = 0


@dataclass(frozen=True)
class Plane:
    """The supporting plane n . p + d = 0, with n pointing towards the sensor."""

    normal: tuple[float, float, float]
    d: float

    def height(self, points: np.ndarray) -> np.ndarray:
        return points @ np.asarray(self.normal) + self.d


@dataclass(frozen=True, eq=False)
class Segment:
    """One object candidate: indices into the segmented cloud and where it is."""

    indices: np.ndarray
    centroid: tuple[float, float, float]
    extent_m: float

    def __len__(self) -> int:
        return len(self.indices)


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The plane, the object segments (largest first) and a label per input point.

    labels: -1 no depth or unassigned, 0 plane, k + 1 segment k.
    """

    plane: Plane
    segments: tuple[Segment, ...]
    labels: np.ndarray


def fit_plane(points: np.ndarray, settings: SegmentSettings) -> tuple[Plane, np.ndarray]:
    """RANSAC on a sample of the points, refined by least squares on the inliers."""
    rng = np.random.default_rng(settings.seed)
    sample = points[rng.choice(len(points), size=min(len(points), 4000), replace=False)]
    triples = sample[rng.integers(0, len(sample), size=(settings.plane_iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normals, axis=1)
    ok = length > 1e-9
    if not ok.any():
        raise CloudError("cloud has no plane: its points are collinear")
    normals = normals[ok] / length[ok, None]
    ds = -(normals * triples[ok, 0]).sum(axis=1)
    scores = (np.abs(sample @ normals.T + ds) < settings.plane_threshold_m).sum(axis=0)
    best = int(np.argmax(scores))
    normal, d = normals[best], ds[best]
    for _ in range(2):  # least-squares refit on the inliers
        inliers = np.abs(points @ normal + d) < settings.plane_threshold_m
        centre = points[inliers].mean(axis=0)
        normal = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][2]
        d = -normal @ centre
    if d < 0:  # the sensor (origin) lies on the positive side
        normal, d = -normal, -d
    inliers = np.abs(points @ normal + d) < settings.plane_threshold_m
    return Plane(tuple(float(x) for x in normal), float(d)), inliers


def segment(cloud: Cloud, settings: SegmentSettings | None = None) -> Segmentation:
    """Plane removal, Euclidean clustering and (optionally) splitting of touching objects."""
    settings = settings or SegmentSettings()
    valid = np.flatnonzero(cloud.valid())
    if len(valid) < 3:
        raise CloudError(f"cloud has {len(valid)} measured points: nothing to segment")
    points = cloud.points[valid].astype(np.float64)
    plane, on_plane = fit_plane(points, settings)
    labels = np.full(len(cloud), -1, dtype=np.int64)
    labels[valid[on_plane]] = 0
    # only what stands on the table: above the plane, not below it or far off
    height = plane.height(points)
    rest = np.flatnonzero(~on_plane & (height > 0) & (height < settings.max_object_extent_m))
    if len(rest) == 0:
        return Segmentation(plane, (), labels)
    cell = np.floor(points[rest] / settings.voxel_m).astype(np.int64)
    _, voxel_of, counts = np.unique(cell, axis=0, return_inverse=True, return_counts=True)
    voxel_of = voxel_of.ravel()
    centres = np.zeros((len(counts), 3))
    np.add.at(centres, voxel_of, points[rest])
    centres /= counts[:, None]
    colours = None
    if cloud.colors is not None and settings.split_touching:
        colours = np.zeros((len(counts), 3))
        np.add.at(colours, voxel_of, cloud.colors[valid[rest]].astype(np.float64))
        colours /= counts[:, None]
    parts = _clusters(centres, colours, counts, settings)
    segments = []
    for voxels in parts:
        members = np.isin(voxel_of, voxels)
        index = valid[rest[members]]
        if len(index) < settings.min_object_points:
            continue
        pts = points[rest[members]]
        extent = float(np.ptp(pts, axis=0).max())
        if extent > settings.max_object_extent_m:
            continue
        segments.append(Segment(index, tuple(float(x) for x in pts.mean(axis=0)), extent))
    segments.sort(key=len, reverse=True)
    for k, seg in enumerate(segments):
        labels[seg.indices] = k + 1
    return Segmentation(plane, tuple(segments), labels)


def _clusters(
    centres: np.ndarray, colours: np.ndarray | None, counts: np.ndarray, settings: SegmentSettings
) -> list[np.ndarray]:
    """Voxel index sets of the clusters (Euclidean, then split along creases and colour)."""
    tree = cKDTree(centres)
    pairs = tree.query_pairs(settings.cluster_tolerance_m, output_type="ndarray")
    cluster_of = _components(len(centres), pairs)
    if not settings.split_touching or len(pairs) == 0:
        return _groups(cluster_of)
    # the cut works on the voxels' direct neighbours: longer edges would bridge a crease
    pairs = tree.query_pairs(settings.split_radius_m, output_type="ndarray")
    normals = _normals(centres, tree, settings.normal_neighbours)
    i, j = pairs[:, 0], pairs[:, 1]
    offset = centres[j] - centres[i]
    offset /= np.maximum(np.linalg.norm(offset, axis=1), 1e-12)[:, None]
    # concave: the normals turn towards each other across the join
    convexity = ((normals[i] - normals[j]) * offset).sum(axis=1)
    angle = np.degrees(np.arccos(np.clip((normals[i] * normals[j]).sum(axis=1), -1, 1)))
    cut = (convexity > 0.0) & (angle > settings.concave_deg)
    if colours is not None:
        colour_step = np.linalg.norm(colours[i] - colours[j], axis=1)
        cut = (cut & (colour_step > settings.colour_edge / 2)) | (
            colour_step > settings.colour_edge
        )
    piece_of = _components(len(centres), pairs[~cut])
    pieces = _groups(piece_of)
    weight = np.bincount(piece_of, weights=counts)
    result = []
    for cluster in _groups(cluster_of):
        inner = np.unique(piece_of[cluster])
        big = inner[weight[inner] >= settings.min_object_points]
        if len(big) <= 1:
            result.append(cluster)
            continue
        # the crumbs of a cut join the big piece nearest to them
        big_voxels = np.concatenate([pieces[b] for b in big])
        owner = np.repeat(np.arange(len(big)), [len(pieces[b]) for b in big])
        _, nearest = cKDTree(centres[big_voxels]).query(centres[cluster])
        result.extend(cluster[owner[nearest] == k] for k in range(len(big)))
    return result


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label of each of n nodes joined by `pairs`."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _groups(label: np.ndarray) -> list[np.ndarray]:
    order = np.argsort(label, kind="stable")
    return np.split(order, np.cumsum(np.bincount(label))[:-1])


def _normals(centres: np.ndarray, tree: cKDTree, k: int = 12) -> np.ndarray:
    """Unit normals from the covariance of each voxel's k nearest neighbours, facing the sensor."""
    k = min(k, len(centres))
    _, nearest = tree.query(centres, k=k)
    neighbours = centres[nearest.reshape(len(centres), -1)]
    centred = neighbours - neighbours.mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", centred, centred)
    normals = np.linalg.eigh(covariance)[1][:, :, 0]
    flip = (normals * centres).sum(axis=1) > 0
    normals[flip] *= -1
    return normals


def object_in_front(segmentation: Segmentation, min_share: float = 0.1) -> Segment | None:
    """The segment nearest the optical axis (smallest angle to +z), or None when there is none.

    Crumbs (fewer than `min_share` of the largest segment's points: clutter, sensor
    noise at edges) are not candidates, so a stray blob near the axis never wins.
    """
    if not segmentation.segments:
        return None
    largest = max(len(s) for s in segmentation.segments)
    candidates = [s for s in segmentation.segments if len(s) >= min_share * largest]

    def off_axis(seg: Segment) -> float:
        x, y, z = seg.centroid
        return float(np.arctan2(np.hypot(x, y), z))

    return min(candidates, key=off_axis)


def object_iou(truth: np.ndarray, labels: np.ndarray) -> list[float]:
    """mOSD-style score: per true object (label // 10 >= 2), IoU with its best segment.

    `truth` is the mOSD label field (0 missing, 1-9 table, 20-29 first object ...),
    `labels` a Segmentation's labels for the same points.
    """
    obj = np.where(truth >= 20, truth // 10, 0)
    scores = []
    for o in np.unique(obj[obj > 0]):
        mine = obj == o
        hit = labels[mine]
        hit = hit[hit > 0]
        if len(hit) == 0:
            scores.append(0.0)
            continue
        best = 0.0
        for s in np.unique(hit):
            segment_mask = labels == s
            inter = np.count_nonzero(segment_mask & mine)
            best = max(best, inter / np.count_nonzero(segment_mask | mine))
        scores.append(best)
    return scores
