"""The Ensemble of Shape Functions (ESF) descriptor of a point cloud, vectorised in numpy.

Wohlkinger & Vincze 2011, as PCL's `pcl::ESFEstimation` computes it (thesis 5.1):
the cloud is centred and scaled into a 64^3 voxel grid (each point occupies its
voxel and the 26 around it); random triples of points give three lines each,
and 3D Bresenham tracing labels a line ON (all voxels occupied), OFF (at most 7)
or MIXED. The 640 values are ten 64-bin histograms in PCL's order:
A3 ON/OFF/MIXED, D3 ON/OFF/MIXED, D2 ON/OFF/MIXED, D2 ratio of MIXED lines,
weighted as PCL weights them and normalised to sum 1. Unlike PCL (which reseeds
from the clock) the sampling takes a seed, so one cloud always gives one vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRID = 64
HALF = GRID // 2
BINS = 64
LENGTH = 10 * BINS
# PCL's histogram weights, in output order (D2 ON and the ratio carry an extra 0.5)
_WEIGHTS = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 0.5, 2.0, 2.0, 1.0], dtype=np.float64)
# bucket widths for line tracing: lines of similar length are traced together
_BUCKETS = (4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60, 64)


@dataclass(frozen=True)
class EsfSettings:
    """How the descriptor samples the cloud; stored with every trained model."""

    samples: int = 20000  # triples, as PCL
    seed: int = 0


def esf(points: np.ndarray, settings: EsfSettings | None = None) -> np.ndarray:
    """The 640-value ESF of an N x 3 array of points (NaN rows are dropped)."""
    settings = settings or EsfSettings()
    xyz = np.asarray(points, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"ESF needs an N x 3 point array, got shape {xyz.shape}")
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    if len(xyz) < 3 or np.ptp(xyz, axis=0).max() <= 0:
        raise ValueError(f"ESF needs at least 3 distinct finite points, got {len(xyz)} points")
    grid = _to_grid(xyz)
    occupied = _voxelize(grid)
    rng = np.random.default_rng(settings.seed)
    p1, p2, p3, sides, angles = _sample_triples(grid, settings.samples, rng)
    cells = [_cell(p) for p in (p1, p2, p3)]
    # lines 1-2, 1-3, 2-3: voxel counts (n) and occupied voxels (inside) along each
    starts = np.concatenate([cells[0], cells[0], cells[1]])
    ends = np.concatenate([cells[1], cells[2], cells[2]])
    n, inside = _trace(occupied, starts, ends)
    return _histograms(sides, angles, n, inside, len(p1))


def _to_grid(xyz: np.ndarray) -> np.ndarray:
    """Centred on the centroid and scaled so the farthest point lies HALF voxels out."""
    centred = xyz - xyz.mean(axis=0)
    radius = np.sqrt((centred**2).sum(axis=1)).max()
    return centred * (HALF / radius)


def _cell(p: np.ndarray) -> np.ndarray:
    """PCL's voxel of a grid coordinate: floor+32 below zero, ceil+31 from zero up."""
    cell = np.where(p < 0, np.floor(p) + HALF, np.ceil(p) + HALF - 1)
    return np.clip(cell, 0, GRID - 1).astype(np.int32)


def _voxelize(grid: np.ndarray) -> np.ndarray:
    """Flat 64^3 occupancy: each point's voxel and its 26 neighbours."""
    occupied = np.zeros((GRID, GRID, GRID), dtype=bool)
    cells = _cell(grid)
    occupied[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    for axis in range(3):  # a 3x3x3 dilation is three 3-wide ones
        grown = occupied.copy()
        lower = [slice(None)] * 3
        upper = [slice(None)] * 3
        lower[axis], upper[axis] = slice(0, -1), slice(1, None)
        grown[tuple(lower)] |= occupied[tuple(upper)]
        grown[tuple(upper)] |= occupied[tuple(lower)]
        occupied = grown
    return occupied.ravel()


def _sample_triples(grid: np.ndarray, samples: int, rng: np.random.Generator):
    """`samples` random triples of distinct points that span a triangle, as PCL keeps them.

    Returns the three corners, the sides a = |p1p2|, b = |p1p3|, c = |p2p3| with the
    D3 value sqrt(area), and the three A3 angle bins.
    """
    parts: list[np.ndarray] = []
    have = 0
    for _ in range(50):
        k = int((samples - have) * 1.2) + 64
        i = rng.integers(0, len(grid), size=(3, k))
        distinct = (i[0] != i[1]) & (i[0] != i[2]) & (i[1] != i[2])
        corners = grid[i[:, distinct]]  # 3 x k x 3
        v21 = corners[1] - corners[0]
        v31 = corners[2] - corners[0]
        v23 = corners[1] - corners[2]
        a, b, c = (np.sqrt(np.einsum("ij,ij->i", v, v)) for v in (v21, v31, v23))
        s = (a + b + c) / 2
        heron = s * (s - a) * (s - b) * (s - c)
        keep = heron > 0.001
        parts.append(
            np.concatenate(
                [
                    corners[:, keep].reshape(3, -1, 3).transpose(1, 0, 2).reshape(-1, 9),
                    np.stack([a, b, c, heron], axis=1)[keep],
                ],
                axis=1,
            )
        )
        have += int(keep.sum())
        if have >= samples:
            break
    else:
        raise ValueError("ESF: the cloud is degenerate (its points span no triangle)")
    table = np.concatenate(parts)[:samples]
    p1, p2, p3 = table[:, 0:3], table[:, 3:6], table[:, 6:9]
    a, b, c, heron = table[:, 9], table[:, 10], table[:, 11], table[:, 12]

    def angle_bin(u: np.ndarray, lu: np.ndarray, v: np.ndarray, lv: np.ndarray) -> np.ndarray:
        cos = np.clip(np.abs(np.einsum("ij,ij->i", u, v)) / (lu * lv), 0.0, 1.0)
        return np.floor(np.arccos(cos) * ((BINS - 1) / (np.pi / 2)) + 0.5).astype(np.int64)

    v21, v31, v23 = p2 - p1, p3 - p1, p2 - p3
    angles = np.stack(
        [angle_bin(v21, a, v31, b), angle_bin(v23, c, v31, b), angle_bin(v23, c, v21, a)]
    )
    sides = np.stack([a, b, c, np.sqrt(np.sqrt(heron))]).astype(np.float64)
    return p1, p2, p3, sides, angles


def _bresenham_table() -> np.ndarray:
    """Offsets of a secondary axis: table[L * 64 + d, i] for a line of span L, axis delta d.

    PCL's `lci` visits max(|dx|, |dy|, |dz|) voxels (at least one), stepping the
    longest axis each time; the other axes' Bresenham steps have the closed form
    floor(i * d / L + (L - 0.5) / (2 L)) (checked against the loop in the tests).
    """
    span = np.arange(GRID)[:, None, None]
    delta = np.arange(GRID)[None, :, None]
    i = np.arange(GRID)[None, None, :]
    safe = np.maximum(span, 1)
    table = np.floor(i * delta / safe + (safe - 0.5) / (2 * safe))
    return np.where(span > 0, table, 0).astype(np.int32).reshape(GRID * GRID, GRID)


_TABLE = _bresenham_table()
_STRIDES = np.array([GRID * GRID, GRID, 1], dtype=np.int32)


def _trace(occupied: np.ndarray, starts: np.ndarray, ends: np.ndarray):
    """Voxel count and occupied-voxel count of each line, as PCL's Bresenham `lci` walks it.

    Lines are sorted by length and traced a bucket of similar lengths at a time, so
    each bucket is one small 2D array (lines x steps) of flat voxel indices.
    """
    delta = ends - starts
    size = np.abs(delta)
    span = size.max(axis=1)
    n = np.maximum(span, 1)
    rows = np.arange(len(delta))
    main = size.argmax(axis=1)  # first maximum: x, then y, then z, as PCL breaks ties
    side1 = np.where(main == 0, 1, 0)
    side2 = np.where(main == 2, 1, 2)
    step = _STRIDES * np.where(delta < 0, -1, 1).astype(np.int32)
    order = np.argsort(n.astype(np.uint8), kind="stable")  # radix sort
    base = (starts * _STRIDES).sum(axis=1).astype(np.int32)[order]
    main_step = step[rows, main][order]
    step1, step2 = step[rows, side1][order], step[rows, side2][order]
    row1 = (span * GRID + size[rows, side1])[order]
    row2 = (span * GRID + size[rows, side2])[order]
    n_sorted = n[order]
    inside = np.zeros(len(delta), dtype=np.int64)
    edges = np.searchsorted(n_sorted, np.array(_BUCKETS), side="right")
    low = 0
    for width, high in zip(_BUCKETS, edges, strict=True):
        if high > low:
            part = slice(low, high)
            i = np.arange(width, dtype=np.int32)
            flat = base[part, None] + main_step[part, None] * i
            flat += _TABLE[:, :width][row1[part]] * step1[part, None]
            flat += _TABLE[:, :width][row2[part]] * step2[part, None]
            # steps past a line's end may leave the grid; they are masked, so clip them
            hit = occupied.take(flat, mode="clip")
            hit &= i < n_sorted[part, None]
            inside[order[part]] = hit.sum(axis=1)
        low = high
    return n, inside


def _histograms(sides, angles, n, inside, count: int) -> np.ndarray:
    a, b, c, d3 = sides
    d2 = np.concatenate([a, b, c])
    # line class: 0 ON (all but one voxel occupied), 1 OFF (at most 7), 2 MIXED
    kind = np.where(inside >= n - 1, 0, np.where(inside <= 7, 1, 2))
    hist = np.zeros((10, BINS), dtype=np.float64)
    d2_bin = np.floor(d2 / d2.max() * (BINS - 1) + 0.5).astype(np.int64)
    for k in range(3):
        hist[6 + k] = np.bincount(d2_bin[kind == k], minlength=BINS)
    mixed = kind == 2
    ratio_bin = np.floor(inside[mixed] / n[mixed] * (BINS - 1) + 0.5).astype(np.int64)
    hist[9] = np.bincount(ratio_bin, minlength=BINS)
    # triple class from its three lines: OFF if few occupied voxels, ON if nearly all
    n3 = n.reshape(3, count)
    in_sum = inside.reshape(3, count).sum(axis=0)
    n_sum = n3.sum(axis=0)
    triple = np.where(in_sum <= 21, 1, np.where(n_sum - in_sum < 4, 0, 2))
    # A3: each angle is weighted by the voxel length of the side opposite it
    opposite = np.stack([n3[2], n3[0], n3[1]]) / 32.0
    d3_bin = np.floor(d3 / d3.max() * (BINS - 1) + 0.5).astype(np.int64)
    for k, row in ((0, 0), (1, 1), (2, 2)):
        sel = triple == k
        hist[row] = np.bincount(
            angles[:, sel].ravel(), weights=opposite[:, sel].ravel(), minlength=BINS
        )
        hist[3 + row] = np.bincount(d3_bin[sel], minlength=BINS)
    hist *= _WEIGHTS[:, None]
    return (hist / hist.sum()).ravel()
