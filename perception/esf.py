"""The Ensemble of Shape Functions (ESF) descriptor of a point cloud, faster than PCL's.

Wohlkinger & Vincze 2011, as PCL's `pcl::ESFEstimation` computes it (thesis 5.1):
the cloud is centred and scaled into a 64^3 voxel grid (each point occupies its
voxel and the 26 around it); random triples of points give three lines each,
and 3D Bresenham tracing labels a line ON (all voxels occupied), OFF (at most 7)
or MIXED. The 640 values are ten 64-bin histograms in PCL's order:
A3 ON/OFF/MIXED, D3 ON/OFF/MIXED, D2 ON/OFF/MIXED, D2 ratio of MIXED lines,
weighted as PCL weights them and normalised to sum 1. Unlike PCL (which reseeds
from the clock) the sampling takes a seed, so one cloud always gives one vector.

The cloud-wide steps (scaling, voxels, the random draws) are numpy; the per-triple
work (sides, angles and walking 60,000 lines voxel by voxel) is one loop compiled
by numba: vectorised numpy spends most of its time building index arrays for the
walk and at best draws level with PCL, the compiled loop is two to three times
faster than PCL. Compiled code is cached next to this file (`cache=True`): only the
first call on a machine compiles (seconds); a new process loads the cache on its
first call (a fraction of a second). The kernels release the GIL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

GRID = 64
HALF = GRID // 2
BINS = 64
LENGTH = 10 * BINS
# PCL's histogram weights, in output order (D2 ON and the ratio carry an extra 0.5)
_WEIGHTS = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 0.5, 2.0, 2.0, 1.0], dtype=np.float64)
_STRIDES = (GRID * GRID, GRID, 1)  # flat voxel index = x * 4096 + y * 64 + z
# histogram rows: the A3, D3 and D2 rows of a class are these plus 0 ON, 1 OFF, 2 MIXED
_A3, _D3, _D2, _RATIO = 0, 3, 6, 9


@dataclass(frozen=True)
class EsfSettings:
    """How the descriptor samples the cloud; stored with every trained model."""

    samples: int = 20000  # triples, as PCL
    seed: int = 0


def esf(points: np.ndarray, settings: EsfSettings | None = None) -> np.ndarray:
    """The 640-value ESF of an N x 3 array of points (NaN rows are dropped)."""
    settings = settings or EsfSettings()
    if settings.samples < 1:
        raise ValueError(f"ESF needs settings.samples >= 1, got {settings.samples}")
    xyz = np.asarray(points, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"ESF needs an N x 3 point array, got shape {xyz.shape}")
    if not np.isfinite(xyz).all():
        xyz = xyz[np.isfinite(xyz[:, 0]) & np.isfinite(xyz[:, 1]) & np.isfinite(xyz[:, 2])]
    if len(xyz) < 3 or not (xyz != xyz[0]).any():
        raise ValueError(f"ESF needs at least 3 distinct finite points, got {len(xyz)} points")
    grid = _to_grid(xyz)
    cells = _cell(grid)
    occupied = _voxelize(cells)
    rng = np.random.default_rng(settings.seed)
    rows = _rows(settings.samples)
    count = 0
    for _ in range(50):
        # PCL draws until it has its triples; a repeated point gives a zero side and
        # fails the same triangle test as a degenerate triple
        draws = rng.integers(0, len(grid), size=(3, int((settings.samples - count) * 1.2) + 64))
        count = _measure(grid, cells, occupied, draws, count, *rows)
        if count == settings.samples:
            break
    else:
        raise ValueError("ESF: the cloud is degenerate (its points span no triangle)")
    hist = _histograms(*rows)
    hist *= _WEIGHTS[:, None]
    return (hist / hist.sum()).ravel()


def _rows(samples: int) -> tuple[np.ndarray, ...]:
    """Empty arrays for `_measure` to fill in, one row per triple.

    They hold the sides a = |p1p2|, b = |p1p3|, c = |p2p3| and sqrt(area); the A3 bins
    at p1, p3 and p2; the voxels of the lines 1-2, 1-3 and 2-3 and how many are occupied.
    """
    sides = np.empty((samples, 4))
    angles, voxels, inside = (np.empty((samples, 3), dtype=np.int64) for _ in range(3))
    return sides, angles, voxels, inside


def _to_grid(xyz: np.ndarray) -> np.ndarray:
    """Centred on the centroid and scaled so the farthest point lies HALF voxels out."""
    centred = xyz - xyz.mean(axis=0)
    radius = np.sqrt((centred[:, 0] ** 2 + centred[:, 1] ** 2 + centred[:, 2] ** 2).max())
    return centred * (HALF / radius)


def _cell(p: np.ndarray) -> np.ndarray:
    """PCL's voxel of a grid coordinate: floor+32 below zero, ceil+31 from zero up."""
    cell = np.where(p < 0, np.floor(p) + HALF, np.ceil(p) + HALF - 1)
    return np.clip(cell, 0, GRID - 1).astype(np.int32)


def _voxelize(cells: np.ndarray) -> np.ndarray:
    """Flat 64^3 occupancy (1 or 0): each point's voxel and its 26 neighbours."""
    occupied = np.zeros((GRID, GRID, GRID), dtype=np.uint8)
    occupied[cells[:, 0], cells[:, 1], cells[:, 2]] = 1
    for axis in range(3):  # a 3x3x3 dilation is three 3-wide ones
        grown = occupied.copy()
        lower = [slice(None)] * 3
        upper = [slice(None)] * 3
        lower[axis], upper[axis] = slice(0, -1), slice(1, None)
        grown[tuple(lower)] |= occupied[tuple(upper)]
        grown[tuple(upper)] |= occupied[tuple(lower)]
        occupied = grown
    return occupied.ravel()


@numba.njit(cache=True, nogil=True)
def _lci(occupied: np.ndarray, start: np.ndarray, end: np.ndarray) -> tuple[int, int]:
    """Voxels and occupied voxels of one line, walked exactly as PCL's Bresenham `lci`.

    PCL visits max(|dx|, |dy|, |dz|) voxels (at least one), stepping the first
    longest axis (x, then y, then z) each time and the other two by their error terms.
    """
    d0, d1, d2 = end[0] - start[0], end[1] - start[1], end[2] - start[2]
    s0 = _STRIDES[0] if d0 >= 0 else -_STRIDES[0]
    s1 = _STRIDES[1] if d1 >= 0 else -_STRIDES[1]
    s2 = _STRIDES[2] if d2 >= 0 else -_STRIDES[2]
    d0, d1, d2 = abs(d0), abs(d1), abs(d2)
    if d0 >= d1 and d0 >= d2:
        span, step, side_a, step_a, side_b, step_b = d0, s0, d1, s1, d2, s2
    elif d1 >= d2:
        span, step, side_a, step_a, side_b, step_b = d1, s1, d0, s0, d2, s2
    else:
        span, step, side_a, step_a, side_b, step_b = d2, s2, d0, s0, d1, s1
    flat = start[0] * _STRIDES[0] + start[1] * _STRIDES[1] + start[2]
    err_a, err_b = 2 * side_a - span, 2 * side_b - span
    inside = 0
    for _ in range(1, span):
        inside += occupied[flat]
        if err_a > 0:
            flat += step_a
            err_a -= 2 * span
        if err_b > 0:
            flat += step_b
            err_b -= 2 * span
        err_a += 2 * side_a
        err_b += 2 * side_b
        flat += step
    return max(span, 1), inside + occupied[flat]


def _angle_table(cells: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """A3 bins without arccos, which costs more than the rest of a triple's geometry.

    PCL's bin of an angle with cosine c, round(arccos(c) * 63 / (pi / 2)), counts the
    thresholds t_j = cos((j + 0.5) * (pi / 2) / 63) at or above c. The thresholds lie
    more than 1/4096 apart, so a cell [k, k + 1) / 4096 of c holds at most one of
    them: bin = above[k] + (c <= within[k]), `within` being -1 where none falls.
    """
    thresholds = np.cos((np.arange(BINS - 1) + 0.5) * (np.pi / 2) / (BINS - 1))
    low = np.arange(cells + 1)[:, None] / cells
    high = low + 1 / cells
    inside = (thresholds >= low) & (thresholds < high)
    above = (thresholds >= high).sum(axis=1)
    within = np.where(inside.any(axis=1), (thresholds * inside).sum(axis=1), -1.0)
    return above, within


_ANGLE_ABOVE, _ANGLE_WITHIN = _angle_table()


@numba.njit(cache=True, nogil=True)
def _angle_bin(twice_dot: float, lengths: float) -> int:
    """PCL's A3 bin of the angle between two sides, folded to 0..90 degrees."""
    cos = min(abs(twice_dot) / (2.0 * lengths), 1.0)
    cell = int(cos * (_ANGLE_ABOVE.shape[0] - 1))
    return _ANGLE_ABOVE[cell] + (cos <= _ANGLE_WITHIN[cell])


@numba.njit(cache=True, nogil=True)
def _measure(grid, cells, occupied, draws, count, sides, angles, voxels, inside) -> int:
    """Fill in the rows after `count` from the drawn triples; return the rows now filled.

    A triple is kept, as PCL keeps it, when it spans a triangle: Heron's
    s(s-a)(s-b)(s-c) > 0.001. Drawing stops when the rows are full.
    """
    for j in range(draws.shape[1]):
        if count == sides.shape[0]:
            break
        i, k, m = draws[0, j], draws[1, j], draws[2, j]
        a2 = b2 = c2 = 0.0
        for axis in range(3):
            a2 += (grid[k, axis] - grid[i, axis]) ** 2
            b2 += (grid[m, axis] - grid[i, axis]) ** 2
            c2 += (grid[m, axis] - grid[k, axis]) ** 2
        a, b, c = np.sqrt(a2), np.sqrt(b2), np.sqrt(c2)
        s = (a + b + c) / 2
        heron = s * (s - a) * (s - b) * (s - c)
        if not heron > 0.001:
            continue
        sides[count, 0], sides[count, 1], sides[count, 2] = a, b, c
        sides[count, 3] = np.sqrt(np.sqrt(heron))
        # the law of cosines gives each corner's dot product from the squared sides
        angles[count, 0] = _angle_bin(a2 + b2 - c2, a * b)  # at p1, between a and b
        angles[count, 1] = _angle_bin(b2 + c2 - a2, c * b)  # at p3, between c and b
        angles[count, 2] = _angle_bin(a2 + c2 - b2, c * a)  # at p2, between c and a
        voxels[count, 0], inside[count, 0] = _lci(occupied, cells[i], cells[k])
        voxels[count, 1], inside[count, 1] = _lci(occupied, cells[i], cells[m])
        voxels[count, 2], inside[count, 2] = _lci(occupied, cells[k], cells[m])
        count += 1
    return count


@numba.njit(cache=True, nogil=True)
def _histograms(sides, angles, voxels, inside) -> np.ndarray:
    """PCL's ten unweighted 64-bin histograms of the measured triples."""
    hist = np.zeros((10, BINS))
    d2_max = sides[:, :3].max()
    d3_max = sides[:, 3].max()
    for t in range(sides.shape[0]):
        for line in range(3):
            n, hits = voxels[t, line], inside[t, line]
            # line class: 0 ON (all but one voxel occupied), 1 OFF (at most 7), 2 MIXED
            kind = 0 if hits >= n - 1 else (1 if hits <= 7 else 2)
            hist[_D2 + kind, int(np.floor(sides[t, line] / d2_max * (BINS - 1) + 0.5))] += 1
            if kind == 2:
                hist[_RATIO, int(np.floor(hits / n * (BINS - 1) + 0.5))] += 1
        # triple class from its three lines: OFF if few occupied voxels, ON if nearly all
        hits = inside[t, 0] + inside[t, 1] + inside[t, 2]
        n = voxels[t, 0] + voxels[t, 1] + voxels[t, 2]
        kind = 1 if hits <= 21 else (0 if n - hits < 4 else 2)
        # A3: each angle is weighted by the voxel length of the side opposite it
        hist[_A3 + kind, angles[t, 0]] += voxels[t, 2] / 32.0
        hist[_A3 + kind, angles[t, 1]] += voxels[t, 0] / 32.0
        hist[_A3 + kind, angles[t, 2]] += voxels[t, 1] / 32.0
        hist[_D3 + kind, int(np.floor(sides[t, 3] / d3_max * (BINS - 1) + 0.5))] += 1
    return hist
