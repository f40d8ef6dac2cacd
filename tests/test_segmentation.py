"""Tabletop segmentation: plane removal, clustering, the object in front, and the IoU score."""

from pathlib import Path

import numpy as np
import pytest

from hardware.protocols import HeadPose
from hardware.sim.depth import SimulatedDepthCamera, TableObject, TableScene
from perception.pointcloud import Cloud, CloudError, read_cloud
from perception.procedural_objects import make_object
from perception.render_views import sample_surface
from perception.segmentation import object_in_front, object_iou, segment

DATA = Path("/work/shared/data/objects/clouds")


def scene(objects, seed=0) -> Cloud:
    """What the simulated depth camera sees of `objects` (kind, x, y) on the table."""
    rng = np.random.default_rng(seed)
    table = TableScene(
        tuple(
            TableObject(kind, sample_surface(make_object(kind), 30_000, rng), x, y)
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


@pytest.mark.skipif(not (DATA / "mosd_learn44.pcd").is_file(), reason="mOSD clouds absent")
def test_real_mosd_scene_objects_are_found():
    cloud = read_cloud(DATA / "mosd_learn44.pcd")
    scores = object_iou(cloud.labels.astype(np.int64), segment(cloud).labels)
    assert len(scores) == 3 and min(scores) > 0.8
