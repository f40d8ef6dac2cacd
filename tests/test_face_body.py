"""Faces fused with bodies: a face passes only on a person's head region, at its depth; a
depth frame that is no use is refused with a reason, and following falls back to colour."""

import logging

import numpy as np
import pytest

from geometry import Pinhole
from hardware.depth_protocol import DepthFrame
from hardware.protocols import DeviceError, HeadPose
from hardware.sim import SimulatedCamera, SimulatedHead
from hardware.sim.bodies import Room
from hardware.sim.depth import SimulatedDepthCamera
from hardware.sim.scenarios import astronaut, second_face
from hardware.sim.world import Waypoint, World
from perception.face_body import FaceBody
from perception.geometry import Box
from perception.pointcloud import CloudError
from perception.tracker import Track
from states.follow_depth import BodyCheck

COLOUR = Pinhole.from_fov(640, 480, (58.0, 45.0))
# The wall in front 3.6 m away, so a poster on it is measured (a farther one is beyond range).
NEAR_ROOM = Room(3.6, 3.0, 3.0, 3.0, 1.2, 2.7)


def scene(person_at, poster_at, pose: HeadPose, room: Room | None = None):
    """The colour camera's faces (name -> truth) and a depth frame, from `pose`."""
    world = World(seed=0, room=room)
    world.add_poster(second_face(), *poster_at, "poster")
    world.add_person(astronaut([Waypoint(0.0, *person_at)]))
    world.head = SimulatedHead(start=pose)
    camera = SimulatedCamera(world)
    camera.open()
    depth = SimulatedDepthCamera(None, world.head.pose_exact, world=world)
    depth.open()
    return {t.name: t for t in camera.truth() if t.in_view}, depth


def test_a_face_on_a_head_passes_and_a_poster_beside_it_is_refused():
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), HeadPose(16.0, 5.0))
    fusion = FaceBody(COLOUR)
    fusion.update(depth.read().points)
    assert len(fusion.regions_) == 1
    assert fusion.on_body(Box(*faces["Astronaut"].box))
    # no body under the poster: its centre lies in no head region
    poster = Box(*faces["poster"].box)
    assert not fusion.on_body(poster)
    assert not any(_inside(poster.center, r.box.scaled(2.0)) for r in fusion.regions_)


def test_a_face_in_a_head_region_at_the_walls_depth_is_refused():
    """A poster just above a person's head, on a wall two metres behind them."""
    faces, depth = scene((20.0, 2.0, 1.6), (20.0, 8.0, 3.6), HeadPose(20.0, 5.0), NEAR_ROOM)
    fusion = FaceBody(COLOUR)
    fusion.update(depth.read().points)
    (region,) = fusion.regions_
    poster = Box(*faces["poster"].box)
    assert _inside(poster.center, region.box.scaled(2.0))  # the image alone would take it
    assert fusion.depth_at(poster) == pytest.approx(3.9, abs=0.2)
    assert not fusion.on_body(poster)
    assert fusion.on_body(Box(*faces["Astronaut"].box))


def test_depth_frames_that_are_no_use_are_refused_with_the_reason():
    fusion = FaceBody(COLOUR)
    _, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), HeadPose(20.0, 5.0))
    fusion.update(depth.read().points)
    assert fusion.regions_
    nothing = SimulatedDepthCamera(None, lambda: HeadPose(20.0, 5.0), max_range_m=0.0)
    nothing.open()
    with pytest.raises(CloudError, match="no measured points"):
        fusion.update(nothing.read().points)
    assert fusion.regions_ == ()  # the last good frame's regions are not trusted on
    one_row = SimulatedDepthCamera(None, lambda: HeadPose(0, 0), intrinsics=Pinhole(640, 1))
    one_row.open()
    with pytest.raises(CloudError, match="grid of H x W x 3 points"):
        fusion.update(one_row.read().points)


def test_without_usable_depth_every_face_may_be_followed_and_the_log_says_so_once(caplog):
    nothing = SimulatedDepthCamera(None, lambda: HeadPose(0.0, 0.0), max_range_m=0.0)
    nothing.open()
    check = BodyCheck(nothing, COLOUR, every=2)
    track = Track(Box(300, 200, 350, 260), (0.0, 0.0), 0.0, 0.0, 3, True)
    with caplog.at_level(logging.WARNING):
        for count in range(6):
            check.frame(count, HeadPose(0.0, 0.0))
            assert check.may_follow(track)
    assert caplog.text.count("following on colour alone") == 1
    assert "no measured points" in caplog.text


def test_a_face_with_no_body_may_not_be_followed_through_the_check():
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), HeadPose(16.0, 5.0))
    check = BodyCheck(depth, COLOUR)
    check.frame(0, HeadPose(16.0, 5.0))
    person, poster = (Box(*faces[n].box) for n in ("Astronaut", "poster"))
    assert check.may_follow(Track(person, (0.0, 0.0), 0.0, 0.0, 3, True))
    assert not check.may_follow(Track(poster, (0.0, 0.0), 0.0, 0.0, 3, True))
    # the head turned 3 degrees right since the depth frame: the face moved left in the image
    turned = person.shifted(*COLOUR.shift_for_turn(*person.center, -3.0, 0.0))
    check.frame(1, HeadPose(13.0, 5.0))
    assert check.may_follow(Track(turned, (0.0, 0.0), 0.0, 0.0, 3, True))


def _inside(point: tuple[float, float], box: Box) -> bool:
    return box.x1 <= point[0] <= box.x2 and box.y1 <= point[1] <= box.y2


class GoesBad:
    """The simulated depth camera until `good` reads are done; then `bad`: a crafted grid of
    points, or an error the device raises (unplugged)."""

    name = "depth camera"

    def __init__(self, depth, good: int, bad):
        self.depth, self.good, self.bad, self.reads = depth, good, bad, 0

    def read(self) -> DepthFrame:
        self.reads += 1
        if self.reads <= self.good:
            return self.depth.read()
        if isinstance(self.bad, Exception):
            raise self.bad
        return DepthFrame(0.0, self.bad)


@pytest.mark.parametrize(
    ("bad", "reason"),
    [
        (np.zeros((480, 640, 3), np.float32), "no measured points"),
        (np.full((480, 640, 3), np.nan, np.float32), "no measured points"),
        (np.zeros((480, 640), np.float32), "grid of H x W x 3 points"),
        (DeviceError("depth camera", "unplugged", "plug it in"), "unplugged"),
    ],
    ids=["zeros", "nan", "not-a-grid", "unplugged"],
)
def test_depth_that_goes_bad_while_a_person_is_followed_falls_back_to_colour(bad, reason, caplog):
    pose = HeadPose(16.0, 5.0)
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), pose)
    check = BodyCheck(GoesBad(depth, 4, bad), COLOUR, every=1)
    person, poster = (
        Track(Box(*faces[n].box), (0.0, 0.0), 0.0, 0.0, 3, True) for n in ("Astronaut", "poster")
    )
    for count in range(4):
        check.frame(count, pose)
        check.follow(person, (person,), {0: "Anna"})
    assert check.person_id is not None and check.held_head() is not None
    assert not check.may_follow(poster)
    with caplog.at_level(logging.WARNING):
        for count in range(4, 12):
            check.frame(count, pose)
            check.follow(person, (person,), {0: "Anna"})  # still followed on colour
            assert check.may_follow(poster)  # colour alone: as without depth
    assert caplog.text.count("following on colour alone") == 1 and reason in caplog.text
    # the body is let go once its track has faded, and no loss is reported: the face is
    # still followed
    assert check.person_id is None and check.held_head() is None and check.lost() is None


def test_a_named_face_names_its_body_and_a_new_face_on_that_body_takes_the_name():
    """Starke's fusion: the body under a named face carries the name, so the face that shows
    on it after a turn is known at once; a face elsewhere is not."""
    pose = HeadPose(16.0, 5.0)
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), pose)
    check = BodyCheck(depth, COLOUR, every=1)
    anna = Track(Box(*faces["Astronaut"].box), (0.0, 0.0), 0.0, 0.0, 3, True, track_id=4)
    poster = Track(Box(*faces["poster"].box), (0.0, 0.0), 0.0, 0.0, 3, True, track_id=5)
    for count in range(4):
        check.frame(count, pose)
        check.follow(None, (anna, poster), {4: "Anna", 5: "Poster"})
        if count < 3:  # the person track is still tentative (k = 1.5 a depth-only frame)
            assert check.name_on(anna) is None
    back = Track(anna.box.shifted(2.0, 1.0), (0.0, 0.0), 0.0, 0.0, 1, True, track_id=9)
    assert check.name_on(back) == "Anna"
    assert check.name_on(poster) is None  # no body: no name carried
    assert check.person_id is None  # nobody was followed, only named


def test_depth_that_fails_while_the_face_is_away_lets_the_body_go_without_a_false_loss():
    """Anna's face is turned away (no face followed) when the depth camera is unplugged:
    Eva has not lost Anna, it has lost its depth camera, and the log says so."""
    pose = HeadPose(16.0, 5.0)
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), pose)
    unplugged = DeviceError("depth camera", "unplugged", "plug it in")
    check = BodyCheck(GoesBad(depth, 4, unplugged), COLOUR, every=1)
    anna = Track(Box(*faces["Astronaut"].box), (0.0, 0.0), 0.0, 0.0, 3, True)
    for count in range(4):
        check.frame(count, pose)
        check.follow(anna, (anna,), {0: "Anna"})
    assert check.person_id is not None
    for count in range(4, 12):
        check.frame(count, pose)
        check.follow(None)  # her face is away
        assert check.lost() is None
    assert check.person_id is None and check.held_head() is None


class HiddenAt:
    """The simulated depth camera, but the reads in `hidden` see the room without anyone
    (the person missed by a depth frame), and from read `gone_from` on for good."""

    name = "depth camera"

    def __init__(self, depth, empty, hidden: set[int], gone_from: int = 10**9):
        self.depth, self.empty, self.hidden, self.gone_from, self.reads = (
            depth,
            empty,
            hidden,
            gone_from,
            0,
        )

    def read(self) -> DepthFrame:
        self.reads += 1
        if self.reads in self.hidden or self.reads >= self.gone_from:
            return self.empty.read()
        return self.depth.read()


def empty_room(pose: HeadPose) -> SimulatedDepthCamera:
    world = World(seed=0)
    world.head = SimulatedHead(start=pose)
    depth = SimulatedDepthCamera(None, world.head.pose_exact, world=world)
    depth.open()
    return depth


def test_one_missed_depth_frame_is_no_loss_of_a_person_just_confirmed():
    """A person track confirmed by depth alone (four frames) fell below kmin at its first
    miss, and Eva said "I have lost Anna" while Anna stood there; she is lost when her
    track ends, a few missed frames later."""
    pose = HeadPose(16.0, 5.0)
    faces, depth = scene((20.0, 2.0, 1.6), (8.0, 10.0, 2.5), pose)
    check = BodyCheck(HiddenAt(depth, empty_room(pose), {5}, gone_from=9), COLOUR, every=1)
    anna = Track(Box(*faces["Astronaut"].box), (0.0, 0.0), 0.0, 0.0, 3, True)
    for count in range(4):
        check.frame(count, pose)
        check.follow(anna, (anna,), {0: "Anna"})
    followed = check.person_id
    assert followed is not None  # k = 6 after four depth-only frames, kmin 5
    for count in range(4, 8):  # her face turns away; read 5 misses her, read 6 sees her
        check.frame(count, pose)
        check.follow(None)
        assert check.lost() is None and check.person_id == followed
        assert check.held_head() is not None  # the head keeps aiming at her head
    said = []
    for count in range(8, 14):  # gone for good from read 9
        check.frame(count, pose)
        check.follow(None)
        said.append(check.lost())
    assert [lost.name for lost in said if lost is not None] == ["Anna"]
    assert check.person_id is None and check.held_head() is None
