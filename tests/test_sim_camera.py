"""Rendering of the simulated camera: protocol, geometry, face detectability, determinism."""

import math

import cv2
import numpy as np
import pytest

from hardware.protocols import Camera, DeviceError, HeadPose
from hardware.sim.camera import SimulatedCamera
from hardware.sim.panorama import make_panorama
from hardware.sim.scenarios import (
    ASTRONAUT,
    POSTER_NAME,
    astronaut,
    astronaut_face,
    poster_scenario,
    second_person,
    walk_scenario,
)
from hardware.sim.world import Person, Waypoint, World
from perception.geometry import Box

CASCADE = cv2.CascadeClassifier(cv2.data.haarcascades + "haarcascade_frontalface_default.xml")
FX = 320 / math.tan(math.radians(29.0))


def detect(image: np.ndarray) -> list[tuple[float, float, float, float]]:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return [(x, y, x + w, y + h) for x, y, w, h in CASCADE.detectMultiScale(gray, 1.1, 5)]


def iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def camera_for(world: World, **kwargs) -> SimulatedCamera:
    camera = SimulatedCamera(world, **kwargs)
    camera.open()
    return camera


def test_implements_the_protocol_and_refuses_to_read_before_open():
    camera = SimulatedCamera(World())
    assert isinstance(camera, Camera)
    assert (camera.name, camera.width, camera.height) == ("simulated camera", 640, 480)
    assert camera.fov_deg == (58.0, 45.0)
    with pytest.raises(DeviceError, match="simulated camera"):
        camera.read()
    camera.open()
    camera.read()
    camera.close()
    with pytest.raises(DeviceError):
        camera.read()


def test_read_does_not_advance_time_and_counts_frames():
    world = walk_scenario()
    world.t = 3.25
    camera = camera_for(world, width=320, height=240)
    frames = [camera.read() for _ in range(3)]
    assert world.t == 3.25
    assert [f.t for f in frames] == [3.25] * 3
    assert [f.index for f in frames] == [0, 1, 2]
    assert frames[0].image.shape == (240, 320, 3) and frames[0].image.dtype == np.uint8
    # Only the sensor noise differs between frames of a still scene.
    difference = frames[0].image.astype(int) - frames[1].image.astype(int)
    assert 0 < np.abs(difference).mean() < 6


@pytest.mark.parametrize("distance", [1.0, 1.5, 2.0, 2.5, 3.0])
def test_rendered_face_is_found_by_viola_jones_on_its_truth_box(distance):
    # The face at several places in the room and in the image.
    views = [((0.0, 0.0), (0.0, 0.0)), ((30.0, 5.0), (15.0, 5.0)), ((-40.0, -5.0), (-58.0, -13.0))]
    views += [((60.0, 10.0), (70.0, -2.0)), ((-70.0, 3.0), (-70.0, 3.0))]
    found = 0
    for (az, el), (pan, tilt) in views:
        world = World()
        world.add_person(astronaut([Waypoint(0.0, az, el, distance)]))
        camera = camera_for(world)
        (truth,) = world.truth(HeadPose(pan, tilt), 640, 480, (58.0, 45.0))
        assert truth.in_view
        boxes = detect(camera.render(HeadPose(pan, tilt)))
        found += any(iou(box, truth.box) > 0.5 for box in boxes)
        # Nothing else in the picture looks like a face.
        assert all(iou(box, truth.box) > 0.3 for box in boxes)
    # Near faces are always found; at 3 m (31 px wide) the detector is at its limit.
    assert found >= (len(views) if distance <= 2.5 else len(views) - 1)


def test_poster_and_second_person_are_found_too():
    world = poster_scenario()
    world.add_person(second_person([Waypoint(0.0, -20.0, -3.0, 1.2)]))
    world.t = 6.0  # the astronaut is at azimuth 0, between the visitor and the poster
    camera = camera_for(world)
    pose = HeadPose(0.0, 4.0)
    boxes = detect(camera.render(pose))
    truths = world.truth(pose, 640, 480, (58.0, 45.0))
    assert {t.name for t in truths} == {POSTER_NAME, ASTRONAUT, "Visitor"}
    for truth in truths:
        assert truth.in_view
        assert any(iou(box, truth.box) > 0.5 for box in boxes), truth.name


def test_a_person_turned_round_shows_the_back_of_the_head_and_no_face():
    world = World()
    world.add_person(astronaut([Waypoint(0.0, 0.0, 0.0, 1.5)], turned_away=((1.0, 4.0),)))
    camera = camera_for(world, noise_sigma=0.0, lighting_drift=0.0)
    pose = HeadPose(0.0, 0.0)
    facing = camera.render(pose)
    world.t = 2.0
    (truth,) = world.truth(pose, 640, 480, (58.0, 45.0))
    assert not truth.facing
    turned = camera.render(pose)
    assert any(iou(box, truth.box) > 0.5 for box in detect(facing)) and detect(turned) == []
    # the middle of the head: eyes, nose and mouth facing; one shaded colour from behind
    middle = Box(*truth.box).scaled(0.5)
    x1, y1, x2, y2 = round(middle.x1), round(middle.y1), round(middle.x2), round(middle.y2)
    spread = [
        float(image[y1:y2, x1:x2].reshape(-1, 3).std(axis=0).max()) for image in (facing, turned)
    ]
    assert spread[1] < 0.5 * spread[0], spread
    world.t = 4.0  # the turn is over
    assert world.truth(pose, 640, 480, (58.0, 45.0))[0].facing


def test_a_turn_must_end_after_it_starts_and_a_poster_cannot_turn():
    with pytest.raises(ValueError, match="must end after it starts"):
        astronaut([Waypoint(0.0, 0.0, 0.0, 1.5)], turned_away=((3.0, 1.0),))
    with pytest.raises(ValueError, match="poster cannot turn"):
        Person(
            "p", astronaut_face(), [Waypoint(0.0, 0, 0, 2)], is_poster=True, turned_away=((0, 1),)
        )


def test_the_face_is_drawn_where_the_truth_says():
    # With noise and lighting off, the person is the difference from an empty room.
    pose = HeadPose(12.0, -4.0)
    empty = camera_for(World(), noise_sigma=0.0, lighting_drift=0.0).render(pose)
    world = World()
    world.add_person(astronaut([Waypoint(0.0, 20.0, 3.0, 1.4)]))
    image = camera_for(world, noise_sigma=0.0, lighting_drift=0.0).render(pose)
    (truth,) = world.truth(pose, 640, 480, (58.0, 45.0))
    changed = np.abs(image.astype(int) - empty.astype(int)).sum(axis=2) > 30
    x1, y1, x2, y2 = truth.box
    # Across the eyes the hair shows each side of the face box, but not far out.
    columns = np.flatnonzero(changed[round(y1 + 0.4 * (y2 - y1))])
    hair = 0.35 * (x2 - x1)
    assert x1 - hair < columns.min() < x1 and x2 < columns.max() + 1 < x2 + hair
    # Across the mouth only the (symmetric) jaw shows, centred on the face.
    columns = np.flatnonzero(changed[round(y1 + 0.8 * (y2 - y1))])
    assert (columns.min() + columns.max() + 1) / 2 == pytest.approx(truth.center[0], abs=1.0)
    assert x1 < columns.min() and columns.max() + 1 < x2
    rows = np.flatnonzero(changed[:, round(truth.center[0])])
    assert y1 - 30 < rows.min() < y1  # the top of the hair is above the face box
    assert rows.max() == 479  # the body reaches down out of the picture


def test_background_follows_the_pinhole_model():
    # What is at the centre when the head pans 10 degrees left was, before,
    # at u = cx - fx * tan(10 deg), left of the centre.
    camera = camera_for(World(), noise_sigma=0.0, lighting_drift=0.0)
    before = camera.render(HeadPose(0.0, 0.0)).astype(np.float32)
    after = camera.render(HeadPose(10.0, 0.0)).astype(np.float32)
    strip = after[140:340, 318:323]
    scores = [-np.abs(before[140:340, u - 2 : u + 3] - strip).mean() for u in range(100, 320)]
    found = 100 + int(np.argmax(scores))
    assert found == pytest.approx(320.5 - FX * math.tan(math.radians(10.0)), abs=1.0)


def test_empty_room_has_no_faces():
    for seed in (0, 1):
        panorama = make_panorama(seed).image
        gray = cv2.cvtColor(panorama, cv2.COLOR_BGR2GRAY)
        height, width = gray.shape
        # Overlapping 640x480 tiles over the whole panorama, across its seam too.
        for y in [*range(0, height - 480, 240), height - 480]:
            for x in range(0, width, 320):
                tile = np.take(gray, np.arange(x, x + 640) % width, axis=1)[y : y + 480]
                assert len(CASCADE.detectMultiScale(tile, 1.1, 5)) == 0, (seed, x, y)
        # And as the camera sees it, with noise, across the head's whole reach.
        camera = camera_for(World(seed=seed))
        for pan in range(-90, 91, 30):
            for tilt in (-30, 0, 30):
                assert detect(camera.render(HeadPose(pan, tilt))) == [], (seed, pan, tilt)


def test_same_seed_same_images_and_different_seed_different_images():
    poses = [HeadPose(0.0, 0.0), HeadPose(35.0, -10.0), HeadPose(-60.0, 12.0)]

    def film(seed: int) -> list[np.ndarray]:
        world = walk_scenario(seed)
        world.head.open()
        camera = camera_for(world)
        images = []
        for pose in poses:
            world.head.move_to(pose)
            world.step(1.0)
            images.append(camera.read().image)
        return images

    first, again, other = film(0), film(0), film(1)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not any(np.array_equal(a, b) for a, b in zip(first, other, strict=True))
