"""The ESF descriptor: PCL's Bresenham line walk, its 640 values, seeds and bad input."""

import numpy as np
import pytest

from perception import esf as esf_module
from perception import esf_kernels
from perception.esf import LENGTH, EsfSettings, esf


def pcl_lci(occupied, start, end):
    """PCL's `lci` loop, step by step (the oracle the vectorised walk must match)."""
    act = list(start)
    d = [e - s for s, e in zip(start, end, strict=True)]
    inc = [-1 if x < 0 else 1 for x in d]
    size = [abs(x) for x in d]
    main = 0 if size[0] >= size[1] and size[0] >= size[2] else (1 if size[1] >= size[2] else 2)
    others = [a for a in range(3) if a != main]
    span = size[main]
    err = {a: 2 * size[a] - span for a in others}
    count = inside = 0
    for _ in range(1, span):
        count += 1
        inside += int(occupied[tuple(act)])
        for a in others:
            if err[a] > 0:
                act[a] += inc[a]
                err[a] -= 2 * span
            err[a] += 2 * size[a]
        act[main] += inc[main]
    return count + 1, inside + int(occupied[tuple(act)])


def test_compiled_line_walk_matches_pcl_loop_exactly():
    rng = np.random.default_rng(3)
    occupied = rng.random((64, 64, 64)) < 0.5
    starts = rng.integers(0, 64, size=(1500, 3)).astype(np.int32)
    ends = rng.integers(0, 64, size=(1500, 3)).astype(np.int32)
    ends[:50] = starts[:50]  # zero-length lines
    ends[50:100, 1:] = starts[50:100, 1:]  # axis-parallel lines
    # ties for the longest axis (PCL steps the first of them; the voxels are the same)
    ends[100:120] = starts[100:120] + [2, 2, 2]
    ends[120:135] = starts[120:135] + [3, -3, 1]
    ends[135:150] = starts[135:150] + [1, 3, -3]
    ends[100:150] = np.clip(ends[100:150], 0, 63)
    flat = occupied.astype(np.uint8).ravel()
    walked = [esf_kernels._lci(flat, s, e) for s, e in zip(starts, ends, strict=True)]
    expected = [pcl_lci(occupied, s, e) for s, e in zip(starts, ends, strict=True)]
    assert walked == expected


def test_angle_bins_from_the_table_are_pcls_rounded_arccos():
    cosines = np.concatenate([np.random.default_rng(4).random(20000), [0.0, 1.0]])
    expected = np.floor(np.arccos(cosines) * (63 / (np.pi / 2)) + 0.5).astype(int)
    # the kernel takes twice the dot product and the product of the side lengths
    binned = [esf_kernels._angle_bin(2 * c * 3.0, 3.0) for c in cosines]
    np.testing.assert_array_equal(binned, expected)


@pytest.mark.parametrize(("cell", "count"), [((10, 20, 30), 27), ((0, 0, 0), 8), ((63, 5, 0), 12)])
def test_each_point_occupies_its_voxel_and_the_26_around_it_inside_the_grid(cell, count):
    occupied = esf_module._voxelize(np.array([cell], dtype=np.int32)).reshape(64, 64, 64)
    assert occupied.sum() == count
    assert occupied[tuple(slice(max(a - 1, 0), a + 2) for a in cell)].all()


def sphere(n=3000, seed=0):
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return 0.05 * p / np.linalg.norm(p, axis=1, keepdims=True)


def box(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, size=(n, 3)) * [0.08, 0.05, 0.03]
    axis = rng.integers(0, 3, n)
    p[np.arange(n), axis] = np.sign(p[np.arange(n), axis]) * np.array([0.08, 0.05, 0.03])[axis]
    return p


def test_descriptor_has_640_values_summing_to_one_and_is_repeatable_per_seed():
    points = sphere()
    a = esf(points, EsfSettings(seed=7))
    assert a.shape == (LENGTH,) == (640,)
    assert a.sum() == pytest.approx(1.0) and (a >= 0).all()
    np.testing.assert_array_equal(a, esf(points, EsfSettings(seed=7)))
    # another seed samples other triples: close, as two PCL runs are (L1 about 0.05-0.08)
    assert 0.01 < np.abs(a - esf(points, EsfSettings(seed=8))).sum() < 0.15


def test_descriptor_ignores_position_scale_and_nan_points():
    points = box()
    moved = np.vstack([points * 1000 + [5, -3, 2], np.full((10, 3), np.nan)])
    a, b = esf(points), esf(moved)
    assert np.abs(a - b).sum() < 0.02


def test_different_shapes_are_further_apart_than_two_samplings():
    same = np.abs(esf(sphere(seed=1)) - esf(sphere(seed=2), EsfSettings(seed=5))).sum()
    other = np.abs(esf(sphere(seed=1)) - esf(box(seed=2))).sum()
    assert other > 3 * same


@pytest.mark.parametrize(
    "points",
    [np.empty((0, 3)), np.full((100, 3), np.nan), np.ones((50, 3)), np.zeros((5, 2))],
    ids=["empty", "all-nan", "one-point", "not-xyz"],
)
def test_unusable_clouds_are_one_clear_error(points):
    with pytest.raises(ValueError, match="ESF"):
        esf(points)


def test_a_sample_count_below_one_is_one_clear_error():
    with pytest.raises(ValueError, match="samples"):
        esf(sphere(), EsfSettings(samples=0))


def test_collinear_points_are_reported_as_degenerate():
    line = np.linspace(0, 1, 200)[:, None] * [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="degenerate"):
        esf(line)
