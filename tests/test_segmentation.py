"""Tabletop segmentation: plane removal, clustering, containers, touching objects, the IoU score."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hardware.protocols import HeadPose
from hardware.sim.depth import SimulatedDepthCamera, TableObject, TableScene
from perception.pointcloud import Cloud, CloudError, read_cloud
from perception.procedural_objects import make_object
from perception.render_views import sample_oriented_surface
from perception.segmentation import SegmentSettings, object_in_front, object_iou, segment

DATA = Path("/work/shared/data/objects/clouds")


def scene(objects, seed=0) -> Cloud:
    """What the simulated depth camera sees of `objects` (kind, x, y) on the table."""
    rng = np.random.default_rng(seed)
    table = TableScene(
        tuple(
            TableObject(kind, *sample_oriented_surface(make_object(kind), 30_000, rng), x, y)
            for kind, x, y in objects
        )
    )
    camera = SimulatedDepthCamera(table, lambda: HeadPose(0.0, -25.0), seed=seed)
    camera.open()
    frame = camera.read()
    return Cloud(frame.points.reshape(-1, 3), frame.colors.reshape(-1, 3), width=640, height=480)


def test_objects_apart_give_one_segment_each_and_the_centre_one_is_in_front():
    cloud = scene([("box", 0.75, 0.3), ("bottle", 0.8, 0.0), ("ball", 0.7, -0.3)])
    result = segment(cloud)
    assert len(result.segments) == 3
    assert result.plane.normal[1] < -0.8  # camera y points down: the table normal points up
    front = object_in_front(result)
    # the bottle stands on the optical axis's azimuth: its centroid has x (right) near 0
    assert abs(front.centroid[0]) < 0.03
    assert np.ptp(cloud.points[front.indices][:, 1]) > 0.2  # 24 cm tall: the bottle
    assert (result.labels[front.indices] > 0).all()


def test_a_cloud_of_only_a_table_has_no_segments():
    result = segment(scene([]))
    assert result.segments == () and object_in_front(result) is None
    assert (result.labels == 0).sum() > 100_000


@pytest.mark.parametrize(
    "points", [np.empty((0, 3)), np.full((100, 3), np.nan)], ids=["empty", "all-nan"]
)
def test_empty_clouds_are_one_clear_error(points):
    with pytest.raises(CloudError, match="nothing to segment"):
        segment(Cloud(points))


def test_object_iou_scores_each_true_object_by_its_best_segment():
    truth = np.array([0, 1, 1, 20, 20, 21, 30, 30, 30, 30])
    labels = np.array([-1, 0, 0, 1, 1, 1, 2, 2, 1, 1])
    # object 2 = points 3-5; segment 1 = points 3,4,5,8,9 -> 3/5. object 3 = 6-9: segment 2 -> 2/4
    assert object_iou(truth, labels) == pytest.approx([0.6, 0.5])


def grid(a: tuple[float, float], b: tuple[float, float], step: float = 0.002):
    """The two coordinates of a 2 mm grid over the ranges a x b (a depth camera's ~1 m spacing)."""
    u, v = np.meshgrid(np.arange(*a, step), np.arange(*b, step))
    return u.ravel(), v.ravel()


TABLE_Y = 0.3  # the sensor looks along +z with y down; the table top is 0.3 m below it


def table(hidden=None) -> np.ndarray:
    """The table top 0.5-1.1 m ahead, without the points an object's body would hide."""
    x, z = grid((-0.3, 0.3), (0.5, 1.1))
    points = np.column_stack([x, np.full_like(x, TABLE_Y), z])
    if hidden is not None:
        (x0, x1), (z0, z1) = hidden
        inside = (points[:, 0] > x0) & (points[:, 0] < x1) & (points[:, 2] > z0)
        points = points[~(inside & (points[:, 2] < z1))]
    return points


def cylinder_wall(centre, radius, degrees, heights) -> np.ndarray:
    """Part of an upright cylinder's wall; 0 degrees faces the sensor."""
    arc, h = grid(tuple(np.radians(degrees) * radius), heights)
    t = arc / radius
    return np.column_stack(
        [centre[0] + radius * np.sin(t), TABLE_Y - h, centre[1] - radius * np.cos(t)]
    )


def box_faces(x, z, top) -> np.ndarray:
    """The front face (at z[0]) and the top face of a box standing on the table."""
    fx, fh = grid(x, (0.0, top))
    tx, tz = grid(x, z)
    return np.vstack(
        [
            np.column_stack([fx, TABLE_Y - fh, np.full_like(fx, z[0])]),
            np.column_stack([tx, np.full_like(tx, TABLE_Y - top), tz]),
        ]
    )


def measured(*parts, seed=0) -> Cloud:
    points = np.vstack(parts)
    points += np.random.default_rng(seed).normal(scale=0.0005, size=points.shape)
    return Cloud(points.astype(np.float32))


def test_object_bottoms_are_not_swallowed_by_the_table_band():
    cloud = scene([("bottle", 0.8, 0.0)])
    result = segment(cloud)
    (bottle,) = result.segments
    # the RANSAC band is 12 mm wide; the table is only what lies within its noise
    assert result.plane.height(cloud.points[bottle.indices].astype(float)).min() < 0.004


def test_a_container_whose_rim_has_no_depth_stays_one_segment():
    # a bowl's outer front wall and, 3.6 cm behind its lost rim, its concave inside
    outer = cylinder_wall((0.0, 0.8), 0.07, (-75, 75), (0.0, 0.06))
    inner = cylinder_wall((0.0, 0.8), 0.066, (105, 255), (0.02, 0.06))
    cloud = measured(table(), outer, inner)
    assert len(segment(cloud).segments) == 1
    apart = segment(cloud, replace(SegmentSettings(), container_gap_m=0.02))
    assert len(apart.segments) == 2  # the join, not the clustering, made it one


def test_an_object_standing_on_another_is_cut_off_along_the_crease():
    # a can (r 3 cm, 10 cm tall, with its lid) on a 6 cm high box
    x, z = grid((-0.03, 0.03), (-0.03, 0.03))
    lid = np.column_stack([x, np.full_like(x, TABLE_Y - 0.16), 0.8 + z])[x**2 + z**2 < 0.03**2]
    can = np.vstack([cylinder_wall((0.0, 0.8), 0.03, (-90, 90), (0.06, 0.16)), lid])
    box = box_faces((-0.1, 0.1), (0.7, 0.9), 0.06)
    cloud = measured(table(hidden=((-0.1, 0.1), (0.7, 0.9))), box, can)
    result = segment(cloud)
    assert len(result.segments) == 2
    heights = [result.plane.height(cloud.points[s.indices].astype(float)) for s in result.segments]
    low, high = sorted(heights, key=np.median)
    assert low.max() < 0.07 and high.min() > 0.05  # cut where the can stands on the box
    whole = segment(cloud, replace(SegmentSettings(), split_touching=False))
    assert len(whole.segments) == 1


@pytest.mark.parametrize(
    "objects",
    [
        [("box", 0.75, 0.0), ("ball", 0.75, -0.09)],
        [("box", 0.75, 0.0), ("bottle", 0.75, 0.09)],
        [("box", 0.75, 0.0), ("mug", 0.75, -0.095)],
    ],
    ids=["box-ball", "box-bottle", "box-mug"],
)
def test_touching_objects_in_the_simulated_scene_are_cut_apart(objects):
    cloud = scene(objects)
    assert len(segment(cloud, replace(SegmentSettings(), split_touching=False)).segments) == 1
    result = segment(cloud)
    assert len(result.segments) == 2
    # camera x points right, world y left: an object at y = +9 cm lies at camera x < 0
    offsets = sorted(s.centroid[0] for s in result.segments)
    expected = sorted(-y for _, _, y in objects)
    assert offsets == pytest.approx(expected, abs=0.04)


@pytest.mark.parametrize("kind", ["bottle", "mug", "bowl", "banana"])
def test_a_single_object_is_not_cut_at_its_own_creases(kind):
    # a bottle's shoulder, a mug's handle and inside, a bowl's inside fold inwards too
    assert len(segment(scene([(kind, 0.7, 0.0)])).segments) == 1


MOSD = sorted(DATA.glob("mosd_*.pcd"))


@pytest.mark.skipif(not MOSD, reason=f"mOSD clouds absent from {DATA}")
@pytest.mark.parametrize("path", MOSD, ids=[p.stem for p in MOSD])
def test_real_mosd_scene_objects_are_found_whole_and_apart(path):
    # learn33/36: bowls and a pot whose rims have no depth; test31/43: objects stacked on others
    cloud = read_cloud(path)
    scores = object_iou(cloud.labels.astype(np.int64), segment(cloud).labels)
    assert min(scores) > 0.85 and np.mean(scores) > 0.9, np.round(scores, 3)
