"""The colour camera sees the table and its objects where the depth camera does."""

import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.ndimage import binary_dilation, binary_erosion

from app.tabletop import make_table_scene
from geometry import Pinhole
from hardware.protocols import HeadPose
from hardware.sim.camera import SimulatedCamera
from hardware.sim.depth import SimulatedDepthCamera, TableScene
from hardware.sim.scenarios import ASTRONAUT_SUIT_BGR, astronaut
from hardware.sim.table_view import TableView
from hardware.sim.world import Waypoint, World

LOOK_DOWN = HeadPose(0.0, -25.0)  # where "what is this" looks
COLOUR = Pinhole.from_fov(640, 480, (58.0, 45.0))


@lru_cache(maxsize=1)
def scene() -> TableScene:
    return make_table_scene()


def colour_camera(world: World) -> SimulatedCamera:
    # no noise and no lighting drift: the colours are the renderer's own
    return SimulatedCamera(world, noise_sigma=0.0, lighting_drift=0.0)


def chroma(bgr: np.ndarray) -> np.ndarray:
    """Colour without brightness: shading scales all three channels alike."""
    bgr = bgr.astype(float)
    return bgr / np.maximum(bgr.sum(axis=-1, keepdims=True), 1.0)


def depth_labels(pose: HeadPose) -> np.ndarray:
    """Per pixel of the colour image: -1 nothing, 0 the table, k the k-th object, as the
    depth camera sees it through the pixel's own ray (the sensors share the head's centre)."""
    camera = SimulatedDepthCamera(scene(), lambda: pose, noise=False)
    camera.open()
    frame = camera.read()
    colours = [scene().table_rgb] + [o.rgb for o in scene().objects]
    depth_label = np.full(frame.colors.shape[:2], -1)
    for k, rgb in enumerate(colours):
        depth_label[np.all(frame.colors == rgb, axis=-1)] = k
    # each colour pixel's centre, as a ray, then as a depth pixel
    x, y = COLOUR.rays(np.arange(COLOUR.width) + 0.5, np.arange(COLOUR.height) + 0.5)
    depth = Pinhole()
    u = np.rint(depth.cx + depth.fx * x).astype(int)
    v = np.rint(depth.cy + depth.fy * y).astype(int)
    return depth_label[np.clip(v, 0, depth.height - 1)[:, None], np.clip(u, 0, depth.width - 1)]


def colour_labels(image: np.ndarray) -> np.ndarray:
    """Per pixel: the table or object whose colour it has (-1 none of them)."""
    references = chroma(np.array([scene().table_rgb] + [o.rgb for o in scene().objects])[:, ::-1])
    distance = np.linalg.norm(chroma(image)[:, :, None, :] - references, axis=-1)
    label = np.argmin(distance, axis=-1)
    label[distance.min(axis=-1) > 0.03] = -1
    return label


# straight ahead (mug, bottle, bowl), and left over the banana to the table's side edge
@pytest.mark.parametrize(("pose", "objects"), [(LOOK_DOWN, 3), (HeadPose(45.0, -25.0), 1)])
def test_colour_image_shows_table_and_objects_where_the_depth_camera_sees_them(pose, objects):
    image = colour_camera(World(table=scene())).render(pose)
    seen_by_depth = depth_labels(pose)
    seen_in_colour = colour_labels(image)
    table = binary_erosion(seen_by_depth == 0, iterations=3)
    assert table.sum() > 50_000
    # where the depth camera sees neither, the room is as it is without a table
    room = binary_erosion(seen_by_depth == -1, iterations=2)
    bare_room = colour_camera(World()).render(pose)
    assert room.sum() > 10_000 and np.array_equal(image[room], bare_room[room])
    assert np.mean(seen_in_colour[table] == 0) > 0.98
    objects_in_view = 0
    for k in range(1, len(scene().objects) + 1):
        depth_mask = seen_by_depth == k
        if depth_mask.sum() < 300:
            continue
        objects_in_view += 1
        inner = binary_erosion(depth_mask, iterations=2)
        assert np.mean(seen_in_colour[inner] == k) > 0.9, scene().objects[k - 1].label
        # the object's pixels in the colour image, near where the depth camera has it
        near = binary_dilation(depth_mask, iterations=10) & (seen_in_colour == k)
        vs, us = np.nonzero(depth_mask)
        vc, uc = np.nonzero(near)
        assert math.dist((us.mean(), vs.mean()), (uc.mean(), vc.mean())) < 1.5
        assert abs(len(uc) - len(us)) < 0.1 * len(us)  # the same size, not just the same place
    assert objects_in_view >= objects


def test_table_and_objects_are_shaded():
    image = colour_camera(World(table=scene())).render(LOOK_DOWN)
    labels = depth_labels(LOOK_DOWN)
    brightness = image.astype(float).sum(axis=-1)
    table = brightness[binary_erosion(labels == 0, iterations=3)]
    assert np.percentile(table, 95) > 1.2 * np.percentile(table, 5)  # nearer the light: brighter
    mug = brightness[binary_erosion(labels == 1, iterations=2)]
    assert mug.std() > 10  # lit by its normals, not one flat colour


def test_level_head_sees_the_table_only_below_its_far_edge():
    bare = TableScene(())  # no objects: only the table can change the image
    pose = HeadPose(0.0, 0.0)
    with_table = colour_camera(World(table=bare)).render(pose)
    without = colour_camera(World()).render(pose)
    rows = np.flatnonzero(np.any(with_table != without, axis=(1, 2)))
    # the far edge lies table_below_m under the head, far_m ahead: straight in front at
    # tilt 0 it is the row whose centre sees below atan(below / far)
    edge = COLOUR.cy + COLOUR.fy * bare.table_below_m / bare.far_m
    first_row = math.ceil(edge - 0.5)
    assert rows.min() == first_row and rows.max() == COLOUR.height - 1
    assert np.all(np.any(with_table[first_row + 1] != without[first_row + 1], axis=-1))


def test_table_out_of_view_costs_nothing_and_changes_nothing():
    pose = HeadPose(0.0, 20.0)  # the bottle's top, the highest thing, is 2 degrees too low
    assert TableView(scene(), COLOUR).layer(pose) is None
    with_table = colour_camera(World(table=scene())).render(pose, index=3)
    without = colour_camera(World()).render(pose, index=3)
    assert np.array_equal(with_table, without)


@pytest.mark.parametrize(("distance_m", "hidden"), [(2.0, True), (0.9, False)])
def test_person_is_hidden_by_the_table_only_when_standing_behind_it(distance_m, hidden):
    world = World(table=TableScene(()))
    world.add_person(astronaut([Waypoint(0.0, 0.0, 0.0, distance_m)]))
    image = colour_camera(world).render(HeadPose(0.0, 0.0))
    # straight ahead, 20 degrees below the axis: the table top 1.02 m away, and the torso
    ray_down = math.radians(20.0)
    row = math.floor(COLOUR.v_of(-20.0))
    assert scene().table_below_m / math.sin(ray_down) == pytest.approx(1.02, abs=0.01)
    pixel = image[row, COLOUR.width // 2].astype(float)
    table_bgr = np.array(scene().table_rgb[::-1], float)
    suit = np.array(ASTRONAUT_SUIT_BGR, float)
    if hidden:
        assert np.linalg.norm(chroma(pixel) - chroma(table_bgr)) < 0.02
    else:
        assert np.linalg.norm(pixel - suit) < 3


def test_sessions_give_the_colour_camera_the_depth_cameras_table(tmp_path):
    from app.config import Config
    from app.devices import build

    built = build(Config(), simulated=True, data=tmp_path)
    assert built.world.table is not None and built.world.table is built.robot.depth.scene
