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
faster than PCL. The compiled loop lives in perception/esf_kernels.py, imported on the
first call (importing numba takes a fraction of a second that a program not using ESF
should not pay). Compiled code is cached next to that file (`cache=True`): only the
first call on a machine compiles (seconds). The kernels release the GIL.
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
    from perception.esf_kernels import histograms, measure  # numba: imported when first used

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
        count = measure(grid, cells, occupied, draws, count, *rows)
        if count == settings.samples:
            break
    else:
        raise ValueError("ESF: the cloud is degenerate (its points span no triangle)")
    hist = histograms(*rows)
    hist *= _WEIGHTS[:, None]
    return (hist / hist.sum()).ravel()


def _rows(samples: int) -> tuple[np.ndarray, ...]:
    """Empty arrays for `measure` to fill in, one row per triple.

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
