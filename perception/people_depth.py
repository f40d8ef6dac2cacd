"""People in an organised RGB-D cloud: ground plane, person clusters, HOG confirmation.

Munaro et al.'s cascade, on a depth camera's grid:

1. every `stride`-th pixel of the grid (a 640x480 cloud is read as 214x160: a person 3 m
   away keeps several hundred points, and the whole pipeline fits a 30 Hz frame);
2. the ground plane by RANSAC (perception/segmentation.py `fit_plane`), restricted to
   normals within `max_tilt_deg` of the expected "up" and to the lowest points along it.
   The expected up is the camera's -y axis unless a `GroundPrior` (from the head's pose)
   says otherwise; a prior height keeps only points near the expected floor. A floor that
   is not in view (fewer than `min_ground_share` of the points on it, closer to the sensor
   than `min_sensor_height_m`, or tilted beyond the prior's angle) is not fitted: it is
   *assumed* perpendicular to the expected up, just below the lowest measured point, so
   heights are then each cluster's height above the lowest thing in view (its own extent
   when it is the lowest: a man's head and shoulders close to the sensor), and
   `Ground.fitted` says so;
3. walls go: vertical planes facing the sensor whose image regions are wider than any
   person (a person near a wall joins it through the floor's noise at their feet);
4. what lies above the floor (by `clearance_m` or `noise_sigmas` of the depth noise there,
   `depth_sigma`), below `max_height_m` and nearer than `max_range_m` goes on a `voxel_m`
   grid and falls into Euclidean clusters (`cluster_tolerance_m`). A Kinect 1's stated
   range ends at 4 m; beyond 4.5 m its noise (3.3 cm, 4 cm at 5 m) is as coarse as the
   voxels, and what is left there is curtains and furniture by a far wall, so a person
   there is not looked for;
5. a cluster is split at its height maxima (Munaro's sub-clustering): cells that are the
   highest within `head_separation_m` on the ground plane are head candidates, and each
   voxel joins the nearest; a piece that does not reach down to within `stand_m` of the
   ground (a raised arm, a hand) joins the nearest piece that does, and pieces whose
   waists touch are one person (both arms up), so only people side by side are cut apart;
6. a piece is a person candidate when it covers `min_pixels`, is `min_height_m` to
   `max_height_m` high (crouching people included: Starke's 0.5-2.5 m), `min_width_m` to
   `max_width_m` wide on the ground and not flat (a poster, a door, a strip of wall: no
   thicker across its thinnest axis than `flat_m` beside the depth noise);
7. the head is the top of the highest height maximum with a body under it (`_head`): the
   person's height is its crown above the ground, not a raised hand's;
8. OpenCV's default HOG people detector scores the colour region of the candidate
   (`hog_score`, 0 its own decision boundary); a person standing on the ground, seen down
   to within `feet_m` of the floor's cut, is reported from `hog_threshold` up; one whose
   bottom is not seen (a coat on a hook, a chair whose legs are hidden behind someone, a
   person behind a table) from 0: depth vouches for a person's size only when it sees
   them from their feet to their crown. `confidence` is the logistic of twice the score.
   Without colour the depth tests alone decide (confidence 0.5).

The thresholds were set on the rendered rooms of perception/people_scenes.py and the
uc3m frames (../shared/data/people_rgbd/); there is no separate development set, so the
figures measured on those frames (README) are not those of unseen data. The range limit
and the feet test came after two false positives there (a curtain 5 m back, a chair
with a jacket whose legs were hidden); both rest on the sensor and the floor's cut, not
on those frames' numbers, but they were checked on the same frames.

Everything is in the sensor frame (x right, y down, z forward, metres).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from geometry import Pinhole
from geometry.depth_noise import depth_sigma
from perception.geometry import Box
from perception.pointcloud import Cloud, CloudError
from perception.segmentation import Plane, SegmentSettings, Voxels, components, fit_plane

CAMERA_UP = (0.0, -1.0, 0.0)  # camera y points down


@dataclass(frozen=True)
class GroundPrior:
    """Where the floor is expected: its normal (towards the sensor: up) in the sensor frame,
    how far it may be off, and optionally the sensor's height above it."""

    normal: tuple[float, float, float] = CAMERA_UP
    max_tilt_deg: float = 35.0
    height_m: float | None = None
    height_tolerance_m: float = 0.3


@dataclass(frozen=True)
class PeopleSettings:
    """Thresholds in metres; the defaults suit a Kinect 1-4.5 m from standing people."""

    stride: int = 3
    ground_band_m: float = 0.05  # RANSAC inlier band: Kinect noise at 3-4 m
    ground_iterations: int = 100  # the lowest points are mostly floor: few hypotheses do
    lowest_share: float = 0.35  # the ground is looked for among this share of lowest points
    min_ground_share: float = 0.03
    min_sensor_height_m: float = 0.3
    clearance_m: float = 0.08  # points this near the ground are floor (noise and feet soles)
    noise_sigmas: float = 2.5  # and so are those within this many depth-noise sigmas of it
    max_range_m: float = 4.5  # a Kinect 1's stated range ends at 4 m; 3.3 cm noise at 4.5
    feet_m: float = 0.05  # a piece seen down to this near the floor's cut stands on its feet
    voxel_m: float = 0.05
    cluster_tolerance_m: float = 0.1
    walls: int = 3
    wall_tilt_deg: float = 60.0
    min_wall_share: float = 0.08
    min_voxels: int = 20
    min_pixels: int = 2000  # of the full grid: a child crouching 5 m away covers some 3500
    head_separation_m: float = 0.5
    stand_m: float = 0.5
    min_height_m: float = 0.5
    max_height_m: float = 2.5
    min_width_m: float = 0.15
    max_width_m: float = 1.6
    flat_m: float = 0.03
    head_m: float = 0.25  # a head is the top this much of a person, and about as wide
    hog_threshold: float = -0.5
    seed: int = 0


@dataclass(frozen=True)
class Ground:
    """The floor plane (normal up, d = the sensor's height above it); `fitted` is False when
    it was assumed (no floor in view)."""

    plane: Plane
    fitted: bool
    points: int


@dataclass(frozen=True, eq=False)
class Person:
    """One person: where they stand, how tall they are, where their head is, how sure.

    `indices` are the person's points in the input cloud (every stride-th pixel);
    `standing` says they are seen down to their feet.
    """

    ground_point: tuple[float, float, float]
    centroid: tuple[float, float, float]
    height_m: float
    box: Box
    head_centre: tuple[float, float, float]
    head_box: Box
    confidence: float
    hog_score: float | None
    standing: bool
    indices: np.ndarray


@dataclass(frozen=True, eq=False)
class PeopleScene:
    """The ground, the people (nearest first) and the candidates HOG turned down."""

    ground: Ground
    people: tuple[Person, ...]
    rejected: tuple[Person, ...]


def cloud_from_depth(
    depth_m: np.ndarray, camera: Pinhole | None, colors: np.ndarray | None = None
) -> Cloud:
    """The organised cloud of a depth image (metres along the optical axis, 0 or NaN where
    unmeasured) through `camera`; `colors` an RGB image of the same size, registered."""
    if camera is None:
        raise CloudError("no camera intrinsics: a depth image needs fx, fy, cx, cy to be a cloud")
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.shape != (camera.height, camera.width):
        raise CloudError(
            f"depth image is {_size(depth.shape)} but the camera's intrinsics are for "
            f"{camera.width}x{camera.height}"
        )
    if colors is not None and colors.shape[:2] != depth.shape:
        raise CloudError(
            f"colour image is {_size(colors.shape)} but the depth image is {_size(depth.shape)}"
        )
    z = np.where(depth > 0, depth, np.nan)
    v, u = np.mgrid[0 : camera.height, 0 : camera.width].astype(np.float32)
    x, y = camera.rays(u, v)
    points = np.stack([x * z, y * z, z], axis=-1).reshape(-1, 3)
    rgb = None if colors is None else colors.reshape(-1, 3).astype(np.uint8)
    return Cloud(points, rgb, width=camera.width, height=camera.height)


def _size(shape: tuple[int, ...]) -> str:
    return f"{shape[1]}x{shape[0]}" if len(shape) >= 2 else f"of shape {shape}"


def detect_people(
    cloud: Cloud,
    prior: GroundPrior | None = None,
    settings: PeopleSettings | None = None,
) -> PeopleScene:
    """The people in an organised cloud; CloudError naming what is wrong for a cloud that
    is unorganised or has no measured point."""
    settings = settings or PeopleSettings()
    prior = prior or GroundPrior()
    if not cloud.organised:
        raise CloudError(
            f"people detection needs an organised cloud (a depth camera's grid); this one is "
            f"{len(cloud)} points in a row"
        )
    s = settings.stride
    rows, cols = np.arange(0, cloud.height, s), np.arange(0, cloud.width, s)
    grid = (rows[:, None] * cloud.width + cols).ravel()  # every stride-th pixel's index
    points = _rows(cloud.points, grid)
    valid = points[:, 2] > 0
    for axis in points.T:  # column by column: ten times faster than all(axis=1)
        valid &= np.isfinite(axis)
    pixel = np.flatnonzero(valid)  # on the strided grid, rows x cols
    if len(pixel) < 3:
        raise CloudError("the depth frame has no measured points (all zero or NaN)")
    index = grid[pixel]
    points = _rows(points, pixel).astype(np.float64)
    ground = _ground(points, prior, settings)
    height = ground.plane.height(points)
    above = np.flatnonzero(
        (height > _floor_cut(points[:, 2], settings))
        & (height < settings.max_height_m)
        & (points[:, 2] < settings.max_range_m)
    )
    grid_shape = (len(rows), len(cols))
    walls = _on_walls(_rows(points, above), pixel[above], grid_shape, ground.plane, settings)
    above = above[~walls]
    image = None if cloud.colors is None else _gray(cloud)
    people, rejected = [], []
    if len(above) >= settings.min_voxels:
        for members in _pieces(_rows(points, above), height[above], ground.plane, settings):
            at = above[members]
            found = _candidate(
                _rows(points, at),
                height[at],
                index[at],
                cloud.width,
                ground.plane,
                image,
                settings,
            )
            if found is not None:
                (people if _confirmed(found, settings) else rejected).append(found)
    people.sort(key=lambda p: p.centroid[2])
    return PeopleScene(ground, tuple(people), tuple(rejected))


def _rows(array: np.ndarray, which: np.ndarray) -> np.ndarray:
    """The rows of `array` at the indices, or under the mask, `which`: np.take and
    np.compress copy the rows of an N x 3 array several times faster than indexing does."""
    if which.dtype == bool:
        return np.compress(which, array, axis=0)
    return np.take(array, which, axis=0)


def _floor_cut(z: np.ndarray, settings: PeopleSettings) -> np.ndarray:
    """How high above the fitted floor a point at depth z must be not to be floor."""
    return np.maximum(settings.clearance_m, settings.noise_sigmas * depth_sigma(z))


def _ground(points: np.ndarray, prior: GroundPrior, settings: PeopleSettings) -> Ground:
    """The fitted floor, or the assumed one when none is in view (see the module's text)."""
    up = np.asarray(prior.normal, dtype=np.float64)
    up /= np.linalg.norm(up)
    rise = points @ up  # height along the expected up, up to a constant
    if prior.height_m is not None:
        candidates = _rows(points, np.abs(rise + prior.height_m) < prior.height_tolerance_m)
    else:
        candidates = _rows(points, rise <= np.quantile(rise, settings.lowest_share))
    fit = _ransac(settings)
    if len(candidates) >= 3:
        try:
            plane, _ = fit_plane(_thinned(candidates), fit, prior=(tuple(up), prior.max_tilt_deg))
        except CloudError:
            plane = None
        if plane is not None:
            on = int(np.count_nonzero(np.abs(plane.height(points)) < settings.ground_band_m))
            if (
                np.dot(plane.normal, up) >= np.cos(np.radians(prior.max_tilt_deg))
                and on >= settings.min_ground_share * len(points)
                and plane.d >= settings.min_sensor_height_m
            ):
                return Ground(plane, True, on)
    lowest = float(np.quantile(rise, 0.002))
    return Ground(Plane(tuple(float(x) for x in up), -lowest), False, 0)


def _ransac(settings: PeopleSettings) -> SegmentSettings:
    """fit_plane's settings for floors and walls: a band as wide as the noise at 3-4 m."""
    return SegmentSettings(
        plane_threshold_m=settings.ground_band_m,
        plane_iterations=settings.ground_iterations,
        voxel_m=settings.clearance_m,
        seed=settings.seed,
    )


def _thinned(points: np.ndarray, most: int = 2000) -> np.ndarray:
    """Every k-th point, at most `most`: RANSAC needs no more to pin a plane down to well
    below the noise (2000 points of 2 cm noise: 0.5 mm), and it scores every hypothesis
    against every point it is given, so more would only cost time."""
    return points[:: max(1, -(-len(points) // most))]


def _on_walls(
    points: np.ndarray,
    pixel: np.ndarray,
    grid_shape: tuple[int, int],
    ground: Plane,
    settings: PeopleSettings,
) -> np.ndarray:
    """Mask of the points on walls: up to `walls` vertical planes facing the sensor, each
    holding `min_wall_share` of the points, of which only the image regions wider than any
    person (`max_width_m`) are wall (a plane also cuts through a person standing across
    it; that cut is a region of its own, a person wide at most). `pixel` is each point's
    flat index in the strided grid, `grid_shape` (rows, columns).

    Without this a person near a wall joins it through the floor's noise at its foot, and
    the wall's flat top falls into person-sized pieces at the height maxima.
    """
    import cv2

    up = np.asarray(ground.normal)
    facing = np.array([0.0, 0.0, -1.0])  # towards the sensor, along the floor
    facing -= up * (facing @ up)
    facing /= np.linalg.norm(facing)
    across = _across(ground)
    fit = _ransac(settings)
    band = np.maximum(settings.ground_band_m, settings.noise_sigmas * depth_sigma(points[:, 2]))
    wall = np.zeros(len(points), bool)
    for _ in range(settings.walls):
        rest = np.flatnonzero(~wall)
        if len(rest) < max(settings.min_voxels, settings.min_wall_share * len(points)):
            break
        left = _rows(points, rest)
        try:
            plane, _ = fit_plane(_thinned(left), fit, prior=(tuple(facing), settings.wall_tilt_deg))
        except CloudError:
            break
        if abs(np.dot(plane.normal, up)) > np.sin(np.radians(10)):
            break  # not vertical: a table top, a slope
        inliers = rest[np.abs(plane.height(left)) < band[rest]]
        if len(inliers) < settings.min_wall_share * len(points):
            break
        image = np.zeros(grid_shape, np.uint8)
        np.put(image, pixel[inliers], 1)
        _, region = cv2.connectedComponents(image, connectivity=8)
        region_of = np.take(region, pixel[inliers])
        flat = _rows(points, inliers) @ across
        wide = np.zeros(region_of.max() + 1, bool)
        for axis in flat.T:  # ufunc.at is fast on one dimension only
            low, high = np.full(len(wide), np.inf), np.full(len(wide), -np.inf)
            np.minimum.at(low, region_of, axis)
            np.maximum.at(high, region_of, axis)
            wide |= high - low > settings.max_width_m
        if not wide.any():
            break
        wall[inliers[wide[region_of]]] = True
    return wall


def _pieces(
    points: np.ndarray, height: np.ndarray, plane: Plane, settings: PeopleSettings
) -> list[np.ndarray]:
    """Indices of each cluster of the above-ground points, people side by side cut apart."""
    from scipy.spatial import cKDTree

    voxels = Voxels.of(points, settings.voxel_m)
    centres = voxels.centres
    # an unbalanced tree builds in half the time and answers as fast on a few thousand voxels
    tree = cKDTree(centres, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(settings.cluster_tolerance_m, output_type="ndarray")
    cluster = components(len(centres), pairs)
    top = np.full(len(centres), -np.inf)
    np.maximum.at(top, voxels.of_point, height)  # each voxel's highest point
    flat = centres @ _across(plane)
    of_point = cluster[voxels.of_point]
    # only clusters with a person's share of voxels and pixels are looked at
    n = cluster.max() + 1
    big = (np.bincount(cluster, minlength=n) >= settings.min_voxels) & (
        np.bincount(of_point, minlength=n) * settings.stride**2 >= settings.min_pixels
    )
    points_of, point_starts = _by_label(of_point, n)
    voxels_of, voxel_starts = _by_label(cluster, n)
    piece = np.zeros(len(centres), np.int64)  # each voxel's piece within its cluster
    pieces = []
    for c in np.flatnonzero(big):
        members = points_of[point_starts[c] : point_starts[c + 1]]
        cells = voxels_of[voxel_starts[c] : voxel_starts[c + 1]]
        footprint = _rows(flat, cells)
        if _by_column(np.ptp, footprint).max() < settings.head_separation_m:
            pieces.append(members)  # too narrow for two people side by side
            continue
        part = _split_at_heads(footprint, top[cells], settings)
        if part.max() > 0:
            part = _join_at_waist(part, cells, pairs, top, settings)
        piece[cells] = part
        piece_of_point = piece[voxels.of_point[members]]
        pieces += [members[piece_of_point == k] for k in np.unique(part)]
    return pieces


def _by_label(label: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The indices sorted by label (0 .. n - 1) and where each label's run starts (n + 1
    entries; label k's are order[starts[k]:starts[k + 1]]): only the runs asked for are cut
    out, not those of the many small clusters."""
    order = np.argsort(label, kind="stable")
    return order, np.concatenate([[0], np.cumsum(np.bincount(label, minlength=n))])


def _split_at_heads(flat: np.ndarray, top: np.ndarray, settings: PeopleSettings) -> np.ndarray:
    """Piece label of each voxel of one cluster: the nearest standing height maximum."""
    from scipy.ndimage import maximum_filter

    cell = settings.voxel_m
    ij, grid = _height_map(flat, top, cell)
    size = 2 * int(round(settings.head_separation_m / cell)) + 1
    peak = (grid == maximum_filter(grid, size=size, mode="constant", cval=-np.inf)) & (
        grid >= settings.min_height_m
    )
    heads = np.argwhere(peak)
    if len(heads) < 2:
        return np.zeros(len(flat), dtype=np.int64)
    centre = (heads + 0.5) * cell
    local = ij * cell + cell / 2
    nearest = np.argmin(_distance2(local, centre), axis=1)
    low = np.full(len(heads), np.inf)
    np.minimum.at(low, nearest, top)  # a piece's lowest voxel top
    # a voxel's top is its highest point, so a leg's voxels sit within a voxel of the floor
    standing = low <= settings.stand_m
    if standing.sum() < 2:
        return np.zeros(len(flat), dtype=np.int64)
    stands = np.flatnonzero(standing)
    owner = stands[np.argmin(_distance2(centre, centre[stands]), axis=1)]
    return owner[nearest]


def _distance2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances between the rows of `a` (N x 2) and those of `b` (M x 2), N x M:
    written out, since numpy sums over a last axis of two some ten times slower."""
    return (a[:, 0, None] - b[:, 0]) ** 2 + (a[:, 1, None] - b[:, 1]) ** 2


def _height_map(flat: np.ndarray, height: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Each point's cell on a `cell` grid over the ground (from the lowest corner), and the
    grid of the highest point in each cell (-inf where none)."""
    ij = np.floor((flat - _by_column(np.min, flat)) / cell).astype(np.int64)
    grid = np.full(_by_column(np.max, ij) + 1, -np.inf)
    # on the flat index: ufunc.at is fast on one dimension only
    np.maximum.at(grid.ravel(), np.ravel_multi_index(ij.T, grid.shape), height)
    return ij, grid


def _by_column(reduce: Callable[[np.ndarray], object], array: np.ndarray) -> np.ndarray:
    """`reduce` (np.min, np.max, np.ptp, np.count_nonzero) of each column of an N x k array:
    numpy reduces along axis 0 row by row, some twenty times slower for a few columns."""
    return np.array([reduce(column) for column in array.T])


def _join_at_waist(
    part: np.ndarray,
    cells: np.ndarray,
    pairs: np.ndarray,
    top: np.ndarray,
    settings: PeopleSettings,
) -> np.ndarray:
    """Join the pieces of one cluster whose waists touch: the voxels at 40-65 % of the
    lower piece's height, connected through that band alone. People standing side by side
    touch at the shoulders or hands if at all; the halves of one person with both arms up
    (two hands, two height maxima) share a waist."""
    n = part.max() + 1
    tall = np.zeros(n)
    np.maximum.at(tall, part, top[cells])
    low = tall.min()
    local = np.full(len(top), -1)
    local[cells] = np.arange(len(cells))
    band = (top[cells] >= 0.4 * low) & (top[cells] <= 0.65 * low)
    i, j = local[pairs[:, 0]], local[pairs[:, 1]]
    keep = (i >= 0) & (j >= 0)
    i, j = i[keep], j[keep]
    keep = band[i] & band[j]
    waist = components(len(cells), np.stack([i[keep], j[keep]], axis=1))
    owner = np.arange(n)
    for w in np.unique(waist[band]):
        joined = np.unique(owner[part[band & (waist == w)]])
        if len(joined) > 1:
            owner[np.isin(owner, joined)] = joined[0]
    return np.unique(owner, return_inverse=True)[1][part]


@lru_cache(maxsize=4)  # one ground a frame, asked for by every piece
def _across(plane: Plane) -> np.ndarray:
    """Two unit vectors spanning the plane (3 x 2): ground-plane coordinates."""
    normal = np.asarray(plane.normal)
    return np.linalg.svd(np.eye(3) - np.outer(normal, normal))[0][:, :2]


def _candidate(
    points: np.ndarray,
    height: np.ndarray,
    index: np.ndarray,
    width: int,
    plane: Plane,
    image: np.ndarray | None,
    settings: PeopleSettings,
) -> Person | None:
    """The person this piece would be, or None when its size or shape is no person's."""
    if (
        len(points) * settings.stride**2 < settings.min_pixels
        or height.max() < settings.min_height_m
    ):
        return None
    top = float(np.quantile(height, 0.995))
    if not settings.min_height_m <= top <= settings.max_height_m:
        return None
    flat = points @ _across(plane)
    spread = np.ptp(np.quantile(flat, [0.02, 0.98], axis=0), axis=0)
    if not settings.min_width_m <= spread.max() <= settings.max_width_m:
        return None
    sample = points[:: max(1, len(points) // 2000)]
    thinnest = np.linalg.svd(sample - sample.mean(axis=0), compute_uv=False)[-1]
    # a flat thing is as thick as the noise: less than flat_m (+- a sigma) beside it
    noise = float(depth_sigma(np.median(sample[:, 2])))
    if thinnest / np.sqrt(len(sample)) < np.hypot(settings.flat_m / 2, noise):
        return None
    normal = np.asarray(plane.normal)
    centroid = points.mean(axis=0)
    ground_point = centroid - normal * plane.height(centroid[None])[0]
    crown, head = _head(flat, height, settings)
    u, v = index % width, index // width
    box = Box(float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1))
    head_box = Box(
        float(u[head].min()),
        float(v[head].min()),
        float(u[head].max() + 1),
        float(v[head].max() + 1),
    )
    lowest = int(np.argmin(height))
    standing = height[lowest] <= _floor_cut(points[lowest, 2], settings) + settings.feet_m
    score = None if image is None else hog_score(image, box)
    confidence = 0.5 if score is None else float(1 / (1 + np.exp(-2 * score)))
    return Person(
        tuple(float(x) for x in ground_point),
        tuple(float(x) for x in centroid),
        crown,
        box,
        tuple(float(x) for x in _rows(points, head).mean(axis=0)),
        head_box,
        confidence,
        score,
        bool(standing),
        index,
    )


def _head(
    flat: np.ndarray, height: np.ndarray, settings: PeopleSettings
) -> tuple[float, np.ndarray]:
    """The top of the head and the mask of the head's points.

    The head is the highest of the height maxima (on a `voxel_m` grid over the ground,
    the highest within half `head_m`: a hand raised beside the head is not to hide it) with
    a body under it: at least half as many points within
    `head_m` across and twice `head_m` down as the maximum with the most. A raised hand is
    higher but has only a forearm under it; a shoulder has as much body under it as the
    head but is lower; and a leaning person's head is off the body's axis, so neither the
    highest point nor the top over the median would do.
    """
    from scipy.ndimage import maximum_filter

    cell = settings.voxel_m
    _, grid = _height_map(flat, height, cell)
    size = 2 * int(round(settings.head_m / 2 / cell)) + 1
    peaks = np.argwhere(
        np.isfinite(grid) & (grid == maximum_filter(grid, size=size, mode="constant", cval=-np.inf))
    )
    tops = grid[peaks[:, 0], peaks[:, 1]]
    near = tops >= height.max() - 2 * settings.head_m
    peaks, tops = peaks[near], tops[near]
    centres = (peaks + 0.5) * cell + _by_column(np.min, flat)
    # points x peaks: within head_m across and 2 head_m down of each peak
    across = _distance2(flat, centres)
    unders = (across < settings.head_m**2) & (height[:, None] >= tops - 2 * settings.head_m)
    counts = _by_column(np.count_nonzero, unders)
    best = int(np.argmax(np.where(counts >= counts.max() / 2, tops, -np.inf)))
    crown = float(np.quantile(height[unders[:, best]], 0.99))
    return crown, unders[:, best] & (height >= crown - settings.head_m)


def _confirmed(person: Person, settings: PeopleSettings) -> bool:
    """HOG's word, with the benefit of the doubt (`hog_threshold` below the detector's own
    boundary, 0) for a person seen standing on their feet: depth has already vouched for
    their height and width. A piece whose bottom is not seen (a coat on a hook, a chair
    behind someone's legs, a person behind a table) must pass the detector's own boundary."""
    if person.hog_score is None:
        return True
    return person.hog_score >= (settings.hog_threshold if person.standing else 0.0)


def _gray(cloud: Cloud) -> np.ndarray:
    import cv2

    rgb = cloud.colors.reshape(cloud.height, cloud.width, 3)
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


_HOG = None


def hog_score(gray: np.ndarray, box: Box) -> float:
    """The best score of OpenCV's default people detector (Dalal-Triggs HOG + linear SVM)
    over windows around `box`, scaled so the person spans the window's 96 of 128 rows; 0 is
    the detector's own decision boundary."""
    import cv2

    global _HOG
    if _HOG is None:
        _HOG = cv2.HOGDescriptor()
        _HOG.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    scale = 96.0 / max(box.height, 1.0)
    # the window's 16-pixel margin around the person, and 8 more for the window to slide
    margin_y, half_w = 24 / scale, max(box.width / 2 + 16 / scale, 40 / scale)
    cx = (box.x1 + box.x2) / 2
    x1, x2 = int(np.floor(cx - half_w)), int(np.ceil(cx + half_w))
    y1, y2 = int(np.floor(box.y1 - margin_y)), int(np.ceil(box.y2 + margin_y))
    h, w = gray.shape
    pad = cv2.copyMakeBorder(
        gray[max(y1, 0) : min(y2, h), max(x1, 0) : min(x2, w)],
        max(-y1, 0),
        max(y2 - h, 0),
        max(-x1, 0),
        max(x2 - w, 0),
        cv2.BORDER_REPLICATE,
    )
    size = (max(64, round(pad.shape[1] * scale)), max(128, round(pad.shape[0] * scale)))
    crop = cv2.resize(pad, size, interpolation=cv2.INTER_AREA)
    _, weights = _HOG.detect(crop, hitThreshold=-10.0, winStride=(8, 8))
    return float(np.max(weights)) if len(weights) else -10.0
