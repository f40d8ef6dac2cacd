"""ESF's per-triple loop, compiled by numba: sides, angles and lines walked voxel by voxel.

perception/esf.py prepares the cloud (scaling, voxels, random draws) and imports this
module on its first call, so only programs that compute ESF import numba.
"""

from __future__ import annotations

import numba
import numpy as np

from perception.esf import BINS, GRID

_STRIDES = (GRID * GRID, GRID, 1)  # flat voxel index = x * 4096 + y * 64 + z
# histogram rows: the A3, D3 and D2 rows of a class are these plus 0 ON, 1 OFF, 2 MIXED
_A3, _D3, _D2, _RATIO = 0, 3, 6, 9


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
def measure(grid, cells, occupied, draws, count, sides, angles, voxels, inside) -> int:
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
def histograms(sides, angles, voxels, inside) -> np.ndarray:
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
