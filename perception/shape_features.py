"""Cheap shape features of one object's points that go with ESF: proportions and profiles.

ESF sees distances, angles and areas of random point triples, but it blurs the
overall proportions, where along the object its mass lies (a knife's blade
against a spoon's bowl) and how its surface bends. These features add them,
invariant to scale, to rotation about the sensor and to point density as ESF
is: the principal axes' spreads, the width profile along the longest axis, the
share of points in a coarse grid over the two main axes, circles fitted to
cross-sections across each axis (a vase or cup is round about its axis, a mug's
handle is not), and histograms of the local surface normals (against the
principal axes and the sensor's rays) and of the local curvature. Axis signs
are fixed by the skew (the heavier end comes first), so a mirrored view gives
the same vector. Points are in the sensor's frame (the sensor at the origin), as
a depth camera gives them.
"""

from __future__ import annotations

import numpy as np

PROFILE_BINS = 8
GRID = (6, 3)
NORMAL_BINS = 8
NORMAL_SAMPLES = 1000  # points whose neighbourhood is fitted; more barely changes a histogram
NEIGHBOURS = 10
SECTIONS = 8  # cross-sections along an axis that each get a circle fit
LENGTH = 5 + 3 * PROFILE_BINS + GRID[0] * GRID[1] + 7 + 2 * SECTIONS + 5 * NORMAL_BINS


def shape_features(points: np.ndarray) -> np.ndarray:
    """LENGTH values for an N x 3 array of points (NaN rows dropped); needs 3+ points."""
    xyz = np.asarray(points, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"shape features need an N x 3 point array, got shape {xyz.shape}")
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    if len(xyz) < 3:
        raise ValueError(f"shape features need at least 3 finite points, got {len(xyz)}")
    centred = xyz - xyz.mean(axis=0)
    eigenvalues, axes = np.linalg.eigh(centred.T @ centred / len(centred))
    eigenvalues, axes = np.maximum(eigenvalues[::-1], 0.0), axes[:, ::-1]
    local = centred @ axes
    # the heavier end first along each axis: the third moment says which end that is
    local *= np.where(np.mean(local**3, axis=0) < 0, -1.0, 1.0)
    lo, hi = np.percentile(local, [2, 98], axis=0)
    extent = np.maximum(hi - lo, 1e-9)
    spread = np.sqrt(eigenvalues / max(eigenvalues[0], 1e-18))
    proportions = [spread[1], spread[2], extent[1] / extent[0], extent[2] / extent[0]]
    proportions.append(extent[2] / max(extent[1], 1e-9))
    # where along the longest axis the points lie, and how wide and thick it is there
    t = np.clip((local[:, 0] - lo[0]) / extent[0], 0.0, 1.0 - 1e-9)
    bins = (t * PROFILE_BINS).astype(np.int64)
    count = np.bincount(bins, minlength=PROFILE_BINS).astype(np.float64)
    profile = [count / len(local)]
    for axis in (1, 2):
        square = np.bincount(bins, weights=local[:, axis] ** 2, minlength=PROFILE_BINS)
        profile.append(np.sqrt(square / np.maximum(count, 1)) / extent[0])
    # the occupancy of a coarse grid over the two main axes (the object's silhouette)
    u = np.clip((local[:, 1] - lo[1]) / extent[1], 0.0, 1.0 - 1e-9)
    cells = bins * GRID[0] // PROFILE_BINS * GRID[1] + (u * GRID[1]).astype(np.int64)
    grid = np.bincount(cells, minlength=GRID[0] * GRID[1]) / len(local)
    sections = _cross_sections(local)
    return np.concatenate([proportions, *profile, grid, sections, _normal_histograms(xyz, axes)])


def _cross_sections(local: np.ndarray) -> np.ndarray:
    """How round the object is about each principal axis, and its radius along the roundest.

    Across each axis, a circle is fitted to each of SECTIONS slices (a partial view of a
    surface of revolution shows arcs of circles). Per axis: the point-weighted mean and the
    largest residual of the fits (relative to the radius); then the roundest axis's index,
    and along it each slice's radius (against the axis's length) and residual.
    """
    fits = [_circle_fits(local, k) for k in range(3)]
    spread = [float(np.sum(residual * share)) for _, residual, share in fits]
    worst = [float(residual.max()) for _, residual, _ in fits]
    roundest = int(np.argmin(spread))
    radius, residual, _ = fits[roundest]
    return np.concatenate(
        [spread, worst, [roundest], np.clip(radius, 0, 10), np.clip(residual, 0, 10)]
    )


def _circle_fits(local: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radius / length, rms residual / radius and share of points of each slice across `axis`.

    An algebraic (Kasa) circle fit per slice, from sums over its points: the least-squares
    u^2 + v^2 + D u + E v + F = 0. Slices of fewer than 10 points give zeros.
    """
    t = local[:, axis]
    u, v = np.delete(local, axis, axis=1).T
    lo, hi = np.percentile(t, [2, 98])
    length = max(hi - lo, 1e-9)
    slices = np.clip(((t - lo) / length * SECTIONS).astype(np.int64), 0, SECTIONS - 1)

    def total(weights: np.ndarray) -> np.ndarray:
        return np.bincount(slices, weights=weights, minlength=SECTIONS)

    count = np.bincount(slices, minlength=SECTIONS).astype(np.float64)
    q = u * u + v * v
    su, sv, suv = total(u), total(v), total(u * v)
    normal = np.stack(
        [
            np.stack([total(u * u), suv, su], -1),
            np.stack([suv, total(v * v), sv], -1),
            np.stack([su, sv, count], -1),
        ],
        1,
    )
    right = -np.stack([total(q * u), total(q * v), total(q)], -1)
    fitted = count >= 10
    normal[~fitted], right[~fitted] = np.eye(3), 0.0
    d, e, f = (np.linalg.pinv(normal) @ right[..., None])[..., 0].T
    cu, cv = -d / 2, -e / 2
    radius = np.sqrt(np.maximum(cu**2 + cv**2 - f, 0.0))
    off = np.hypot(u - cu[slices], v - cv[slices]) - radius[slices]
    residual = np.sqrt(total(off * off) / np.maximum(count, 1))
    radius = np.where(fitted, np.minimum(radius, 10 * length), 0.0)
    residual = np.where(fitted, residual / np.maximum(radius, 1e-9 * length + 1e-12), 0.0)
    return radius / length, residual, count / len(t)


def _normal_histograms(xyz: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """|normal . axis| for the three principal axes and the sensor's ray, and curvature.

    Normals and curvature (the smallest share of the neighbourhood's variance,
    3 l0 / (l0 + l1 + l2), 0 on a plane and 1 for isotropic scatter) come from
    the NEIGHBOURS nearest points of evenly spread sample points.
    """
    from scipy.spatial import cKDTree  # here: importing SciPy's spatial costs every start

    centred = xyz - xyz.mean(axis=0)
    count = min(NORMAL_SAMPLES, len(xyz))
    sample = np.linspace(0, len(xyz) - 1, count).astype(np.int64)
    _, near = cKDTree(centred).query(centred[sample], k=min(NEIGHBOURS, len(xyz)))
    patch = centred[near] - centred[near].mean(axis=1, keepdims=True)
    variance, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", patch, patch))
    normal = vectors[:, :, 0]
    ray = xyz[sample] / np.maximum(np.linalg.norm(xyz[sample], axis=1, keepdims=True), 1e-12)
    cosines = [np.abs(normal @ axes[:, k]) for k in range(3)]
    cosines.append(np.abs(np.einsum("ij,ij->i", normal, ray)))
    # eigh can give a flat patch a tiny negative variance
    curvature = np.sqrt(
        3 * np.maximum(variance[:, 0], 0.0) / np.maximum(variance.sum(axis=1), 1e-30)
    )
    histograms = [
        np.histogram(np.clip(v, 0.0, 1.0), bins=NORMAL_BINS, range=(0.0, 1.0))[0]
        for v in (*cosines, curvature)
    ]
    return np.concatenate(histograms) / count
