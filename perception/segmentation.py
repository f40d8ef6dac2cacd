"""Tabletop segmentation: remove the supporting plane, cluster the rest, pick the object in front.

Thesis 5.2 used PCL's RANSAC plane fit and Euclidean clustering. Three things
cost it on real Kinect clouds (the labelled mOSD scenes), and each has a fix here:

- the plane's inlier band (12 mm, wide enough to fit a noisy table) swallowed the
  bottom centimetre of every object: only points within a few noise sigmas of the
  fitted plane are table;
- a container (bowl, pot, cup) whose rim got no depth falls apart into its outer
  wall and its inside; an inside is the one surface of a tabletop scene that is
  concave as seen from the sensor, so a concave part joins the nearest wall;
- objects that touch or stand on each other come out as one cluster: it is cut
  along concave creases (LCCP's idea: where two convex objects meet, the surface
  folds inwards); the surface near a crease is set aside so that the crease need not
  close, and pieces whose common border is not a crease on average are joined again.

Everything runs on 5 mm voxels with k-d tree neighbourhoods, so organised and
unorganised clouds are treated alike.

SciPy's sparse graphs and k-d trees are imported in the functions that use them: at the
top they cost every start of Eva half a second, for the first "what is this".
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.pointcloud import Cloud, CloudError


@dataclass(frozen=True)
class SegmentSettings:
    """Thresholds in metres and degrees; the defaults suit a Kinect 0.5-1.5 m from a table."""

    voxel_m: float = 0.005  # clustering runs on voxel centres: fast and density-independent
    plane_threshold_m: float = 0.012  # RANSAC inlier band for fitting the table
    table_sigmas: float = 3.0  # table = within this many depth-noise sigmas of the plane
    plane_iterations: int = 300
    cluster_tolerance_m: float = 0.012  # also the neighbourhood that gives each voxel's normal
    min_object_points: int = 150
    max_object_extent_m: float = 0.6
    split_touching: bool = True
    concave_deg: float = 20.0  # a crease folding inwards more than this separates objects
    crease_reach_m: float = 0.015  # surface this near a crease is assigned, not a core
    split_radius_m: float = 0.009  # direct neighbours (voxel diagonals) for creases
    container_gap_m: float = 0.05  # widest rim without depth between a container's wall and inside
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


def fit_plane(
    points: np.ndarray,
    settings: SegmentSettings,
    prior: tuple[tuple[float, float, float], float] | None = None,
) -> tuple[Plane, np.ndarray]:
    """RANSAC on a sample of the points, refined by least squares on the sample's inliers.

    Returns the plane and the mask of table points: those within `table_sigmas`
    robust standard deviations of it (at least half a voxel, at most the RANSAC band).
    `prior` (a unit normal, degrees) keeps only hypotheses whose normal lies within that
    angle of it: the floor under people is seldom the largest plane in view (walls are).
    """
    rng = np.random.default_rng(settings.seed)
    # 20k points pin a plane down to far below the depth noise; all of them would be slow
    sample = points[rng.choice(len(points), size=min(len(points), 20_000), replace=False)]
    scored = sample[:4000]
    triples = scored[rng.integers(0, len(scored), size=(settings.plane_iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normals, axis=1)
    ok = length > 1e-9
    if prior is not None:
        cos_max = np.cos(np.radians(prior[1]))
        ok &= np.abs(normals @ np.asarray(prior[0])) >= cos_max * np.maximum(length, 1e-9)
    if not ok.any():
        raise CloudError(
            "cloud has no plane: its points are collinear"
            if prior is None
            else f"cloud has no plane within {prior[1]:g} degrees of the expected normal"
        )
    normals = normals[ok] / length[ok, None]
    ds = -(normals * triples[ok, 0]).sum(axis=1)
    scores = (np.abs(scored @ normals.T + ds) < settings.plane_threshold_m).sum(axis=0)
    best = int(np.argmax(scores))
    normal, d = normals[best], ds[best]
    for _ in range(2):  # least-squares refit on the inliers
        inliers = sample[np.abs(sample @ normal + d) < settings.plane_threshold_m]
        centre = inliers.mean(axis=0)
        centred = inliers - centre
        normal = np.linalg.eigh(centred.T @ centred)[1][:, 0]
        d = -normal @ centre
    if d < 0:  # the sensor (origin) lies on the positive side
        normal, d = -normal, -d
    band = np.abs(sample @ normal + d)
    band = band[band < settings.plane_threshold_m]
    sigma = 1.4826 * np.median(band)  # robust: object bottoms in the band do not inflate it
    # a noise-free plane has sigma 0: half a voxel is then the margin, since the points
    # within it would share voxels with the plane's
    margin = np.clip(
        settings.table_sigmas * sigma, settings.voxel_m / 2, settings.plane_threshold_m
    )
    on_plane = np.abs(points @ normal + d) < margin
    return Plane(tuple(float(x) for x in normal), float(d)), on_plane


@dataclass(frozen=True, eq=False)
class Voxels:
    """Points on a voxel grid: centres and point counts (the above-table points here,
    the above-floor points in perception/people_depth.py)."""

    centres: np.ndarray
    counts: np.ndarray
    of_point: np.ndarray  # voxel index of each point

    @classmethod
    def of(cls, points: np.ndarray, size: float) -> Voxels:
        cell = np.floor(points / size).astype(np.int64)
        cell -= cell.min(axis=0)
        span = cell.max(axis=0) + 1
        key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
        _, of_point, counts = np.unique(key, return_inverse=True, return_counts=True)
        centres = np.stack(
            [np.bincount(of_point, weights=x, minlength=len(counts)) for x in points.T], axis=1
        )
        return cls(centres / counts[:, None], counts, of_point)


def segment(cloud: Cloud, settings: SegmentSettings | None = None) -> Segmentation:
    """Plane removal, Euclidean clustering, container joining and splitting of touching objects."""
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
    voxels = Voxels.of(points[rest], settings.voxel_m)
    part_of_point = _parts(voxels, plane, settings)[voxels.of_point]
    segments = []
    for members in _groups(part_of_point):
        if len(members) < settings.min_object_points:
            continue
        pts = points[rest[members]]
        extent = float(np.ptp(pts, axis=0).max())
        if extent > settings.max_object_extent_m:
            continue
        index = valid[rest[members]]
        segments.append(Segment(index, tuple(float(x) for x in pts.mean(axis=0)), extent))
    segments.sort(key=len, reverse=True)
    for k, seg in enumerate(segments):
        labels[seg.indices] = k + 1
    return Segmentation(plane, tuple(segments), labels)


def _parts(voxels: Voxels, plane: Plane, settings: SegmentSettings) -> np.ndarray:
    """Part label of each voxel: Euclidean clusters, cut at creases, containers joined."""
    from scipy.spatial import cKDTree

    centres = voxels.centres
    tree = cKDTree(centres)
    pairs = tree.query_pairs(settings.cluster_tolerance_m, output_type="ndarray")
    part = components(len(centres), pairs)
    if len(centres) < 3:
        return part
    normals = _normals(centres, pairs)
    # creases and concavity are judged between direct neighbours: longer edges would
    # bridge a crease
    pairs = tree.query_pairs(settings.split_radius_m, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    offset = centres[j] - centres[i]
    offset /= np.maximum(np.linalg.norm(offset, axis=1), 1e-12)[:, None]
    # > 0 where the normals turn towards each other across the join: concave
    concavity = ((normals[i] - normals[j]) * offset).sum(axis=1)
    if settings.split_touching:
        pieces = _split(part, voxels, pairs, normals, concavity, settings)
        pieces = _join_convex(pieces, pairs, concavity, settings.concave_deg)
        part = _join_recesses(pieces, part, voxels.centres, plane, settings.voxel_m)
    return _join_containers(part, voxels, pairs, concavity, settings)


def _split(
    cluster_of: np.ndarray,
    voxels: Voxels,
    pairs: np.ndarray,
    normals: np.ndarray,
    concavity: np.ndarray,
    settings: SegmentSettings,
) -> np.ndarray:
    """Cut clusters of touching objects apart along concave creases.

    A crease seldom closes: where it meets the silhouette a thin bridge of surface
    joins the two objects. So the surface within `crease_reach_m` of a crease is set
    aside, what remains falls apart into cores, and every voxel then joins the core it
    reaches first along the surface without crossing a crease.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    i, j = pairs[:, 0], pairs[:, 1]
    angle = np.degrees(np.arccos(np.clip((normals[i] * normals[j]).sum(axis=1), -1, 1)))
    cut = (concavity > 0.0) & (angle > settings.concave_deg)
    if not cut.any():
        return cluster_of
    centres, n = voxels.centres, len(voxels.centres)
    distance, _ = cKDTree(centres[np.unique(pairs[cut])]).query(
        centres, distance_upper_bound=settings.crease_reach_m
    )
    core = ~np.isfinite(distance)
    core_of = components(n, pairs[~cut & core[i] & core[j]])
    weight = np.bincount(core_of, weights=voxels.counts * core)
    seed = core & (weight[core_of] >= settings.min_object_points)
    # only clusters holding two or more object-sized cores are split
    cores_in = np.bincount(np.unique(cluster_of[seed] * n + core_of[seed]) // n, minlength=n)
    seed &= cores_in[cluster_of] >= 2
    if not seed.any():
        return cluster_of
    split = cores_in[cluster_of] >= 2
    uncut = pairs[~cut]
    graph = coo_matrix(
        (
            np.linalg.norm(centres[uncut[:, 0]] - centres[uncut[:, 1]], axis=1) + 1e-9,
            (uncut[:, 0], uncut[:, 1]),
        ),
        shape=(n, n),
    ).tocsr()
    _, _, source = dijkstra(
        graph, directed=False, indices=np.flatnonzero(seed), min_only=True, return_predecessors=True
    )
    part = cluster_of.copy()
    label = np.where(source >= 0, core_of[np.maximum(source, 0)], -1)
    for cluster in np.unique(cluster_of[split]):
        members = np.flatnonzero(cluster_of == cluster)
        lost = members[label[members] < 0]
        if len(lost):  # cut off by creases all round: the nearest core takes it
            reached = members[label[members] >= 0]
            _, nearest = cKDTree(centres[reached]).query(centres[lost])
            label[lost] = label[reached[nearest]]
    part[split] = cluster_of.max() + 1 + label[split]
    return part


def _join_convex(
    pieces: np.ndarray, pairs: np.ndarray, concavity: np.ndarray, concave_deg: float
) -> np.ndarray:
    """Join neighbouring pieces unless their common border is a crease: on average it must
    fold inwards by at least half of `concave_deg` (two objects meet in a fold all along;
    the noise of a flat face, a box's edge or a bottle's shoulder fold little on average).

    The border with the most convex fold in total is joined first and the borders of the
    joined piece are pooled, so that a short convex leak beside a long crease does not
    join two objects.
    """
    i, j = pieces[pairs[:, 0]], pieces[pairs[:, 1]]
    border = i != j
    if not border.any():
        return pieces
    # only pieces with a border take part: a small table of them, not one of all clusters
    label, ends = np.unique(np.stack([i[border], j[border]]), return_inverse=True)
    n = len(label)
    fold = np.zeros((n, n))  # summed concavity and pair count of each border
    count = np.zeros((n, n))
    np.add.at(fold, (ends[0], ends[1]), concavity[border])
    np.add.at(count, (ends[0], ends[1]), 1)
    fold, count = fold + fold.T, count + count.T
    # neighbours whose normals differ by t fold by |n_i - n_j| = 2 sin(t / 2)
    crease = 2 * np.sin(np.radians(concave_deg) / 4)
    owner = np.arange(n)
    while True:
        flat = (count > 0) & (fold <= crease * count)
        if not flat.any():
            break
        a, b = np.unravel_index(np.argmin(np.where(flat, fold, np.inf)), fold.shape)
        for table in (fold, count):  # b joins a
            table[a] += table[b]
            table[:, a] += table[:, b]
            table[b], table[:, b], table[a, a] = 0, 0, 0
        owner[owner == b] = a
    joined = np.arange(pieces.max() + 1)
    joined[label] = label[owner]
    return joined[pieces]


def _join_recesses(
    pieces: np.ndarray,
    cluster_of: np.ndarray,
    centres: np.ndarray,
    plane: Plane,
    tolerance: float,
) -> np.ndarray:
    """Undo the cuts that found no second object: a piece lying within another piece of its
    cluster (no higher, no lower and inside its footprint: a recessed lid, a pot's floor)
    is part of it. An object standing on another rises above it, one beside it stands
    outside its footprint. Heights are compared to within `tolerance` (a voxel)."""
    from scipy.spatial import ConvexHull

    normal = np.asarray(plane.normal)
    height = plane.height(centres)
    across = np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2]
    flat = centres @ across  # footprint coordinates on the table
    joined = np.arange(pieces.max() + 1)
    for cluster in np.unique(cluster_of[pieces != cluster_of]):
        inner = np.unique(pieces[cluster_of == cluster])
        members = {k: np.flatnonzero(pieces == k) for k in inner}
        by_size = sorted(inner, key=lambda k: len(members[k]))
        for small_k, small in ((k, members[k]) for k in by_size):
            for big_k in reversed(by_size):
                big = members[big_k]
                if big_k == small_k or len(big) < len(small) or len(big) < 4:
                    continue
                low, high = height[big].min() - tolerance, height[big].max() + tolerance
                if height[small].min() < low or height[small].max() > high:
                    continue
                # inside the hull: n . x + c <= 0 for every facet; "QJ" copes with a flat piece
                facets = ConvexHull(flat[big], qhull_options="QJ").equations
                inside = (flat[small] @ facets[:, :2].T + facets[:, 2] <= 0).all(axis=1)
                if inside.mean() > 0.9:  # all but the noise at its edge
                    joined[small_k] = joined[big_k]
                    break
    return joined[pieces]


def _join_containers(
    part: np.ndarray,
    voxels: Voxels,
    pairs: np.ndarray,
    concavity: np.ndarray,
    settings: SegmentSettings,
) -> np.ndarray:
    """Join each part that is concave on average (a container's inside) to the nearest
    object-sized convex part within `container_gap_m` (its outer wall)."""
    from scipy.spatial import cKDTree

    i, j = pairs[:, 0], pairs[:, 1]
    inside = part[i] == part[j]
    n = part.max() + 1
    concave = np.bincount(part[i[inside]], weights=concavity[inside], minlength=n) > 0
    wall = ~concave & (np.bincount(part, weights=voxels.counts) >= settings.min_object_points)
    if not concave.any() or not wall.any():
        return part
    walls = np.flatnonzero(wall[part])
    tree = cKDTree(voxels.centres[walls])
    joined = np.arange(n)
    for p in np.flatnonzero(concave):
        distance, nearest = tree.query(
            voxels.centres[part == p], distance_upper_bound=settings.container_gap_m
        )
        if np.isfinite(distance).any():
            joined[p] = part[walls[nearest[np.argmin(distance)]]]
    return joined[part]


def components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label of each of n nodes joined by `pairs`."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _groups(label: np.ndarray) -> list[np.ndarray]:
    """Indices of each label value (0 .. max), in label order."""
    order = np.argsort(label, kind="stable")
    return np.split(order, np.cumsum(np.bincount(label))[:-1])


def _normals(centres: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Unit normals from the covariance of each voxel's neighbourhood in `pairs` (and
    itself), facing the sensor."""
    n = len(centres)
    ends = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    offset = (centres[np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])] - centres[ends]).T
    count = np.bincount(ends, minlength=n)
    mean = np.stack([np.bincount(ends, weights=x, minlength=n) for x in offset]) / count
    covariance = np.empty((n, 3, 3))
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        moment = np.bincount(ends, weights=offset[a] * offset[b], minlength=n) / count
        covariance[:, a, b] = covariance[:, b, a] = moment - mean[a] * mean[b]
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


def outline_directions(points: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The convex hull of points (camera frame: x right, y down, z forward) as directions,
    degrees right of and below the optical axis (the overlay draws it for any camera)."""
    points = points[np.isfinite(points).all(axis=1) & (points[:, 2] > 0)]
    if len(points) < 3:
        return ()
    directions = np.degrees(np.arctan2(points[:, :2], points[:, 2:3])).astype(np.float32)
    hull = cv2.convexHull(directions).reshape(-1, 2)
    return tuple((float(r), float(d)) for r, d in hull)
