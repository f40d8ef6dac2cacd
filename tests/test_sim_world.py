"""Geometry and time of the simulated world, and the key times of the scenarios."""

import math

import numpy as np
import pytest

from geometry import Pinhole
from hardware.protocols import HeadPose
from hardware.sim.bodies import Cylinder
from hardware.sim.depth import head_rotation
from hardware.sim.scenarios import (
    ASTRONAUT,
    LEAVES_REACH,
    POSTER_NAME,
    POSTER_PLACE,
    RETURNS_TO_REACH,
    WALK_PATH,
    WALK_START,
    astronaut,
    astronaut_face,
    poster_scenario,
    walk_scenario,
)
from hardware.sim.world import Person, Waypoint, World

W, H, FOV = 640, 480, (58.0, 45.0)
FX = 320 / math.tan(math.radians(29.0))
FY = 240 / math.tan(math.radians(22.5))


def world_with_face(azimuth: float, elevation: float, distance: float) -> World:
    world = World()
    world.add_person(astronaut([Waypoint(0.0, azimuth, elevation, distance)]))
    return world


def face_seen(world: World, pose: HeadPose):
    (face,) = world.truth(pose, W, H, FOV)
    return face


def test_paths_interpolate_linearly_and_hold_at_both_ends():
    person = Person("p", astronaut_face(), [Waypoint(1.0, 0, 0, 1.0), Waypoint(3.0, 20, -4, 2.0)])
    assert person.at(0.0) == Waypoint(0.0, 0.0, 0.0, 1.0)
    assert person.at(2.5) == Waypoint(2.5, 15.0, -3.0, 1.75)
    assert person.at(99.0) == Waypoint(99.0, 20.0, -4.0, 2.0)


def test_step_advances_time_and_the_head_only():
    world = walk_scenario()
    world.head.open()
    world.head.move_to(HeadPose(30.0, 0.0))
    for _ in range(50):
        world.step(0.1)
    assert world.t == pytest.approx(5.0)
    assert world.head.pose_exact() == HeadPose(30.0, 0.0)
    # People are functions of t alone: jumping straight to t sees them in the same place.
    jumped = walk_scenario()
    jumped.t = world.t
    pose = HeadPose(0.0, 0.0)
    assert jumped.truth(pose, W, H, FOV) == world.truth(pose, W, H, FOV)


def test_projection_signs_follow_the_conventions():
    # Left of and above the optical axis: smaller u and smaller v than the centre.
    face = face_seen(world_with_face(10.0, 5.0, 1.5), HeadPose(0.0, 0.0))
    u, v = face.center
    assert u < W / 2 and v < H / 2
    assert u == pytest.approx(W / 2 - FX * math.tan(math.radians(10.0)))
    assert v == pytest.approx(H / 2 - FY * math.tan(math.radians(5.0)))
    x1, y1, x2, y2 = face.box
    assert x1 < u < x2 and y1 < v < y2
    # The head turned further left than the face: the face is now right of centre.
    u, v = face_seen(world_with_face(10.0, 5.0, 1.5), HeadPose(20.0, 10.0)).center
    assert u > W / 2 and v > H / 2


def test_turning_the_head_by_the_face_offset_centres_it():
    world = world_with_face(23.0, -7.0, 2.0)
    start = HeadPose(-5.0, 4.0)
    u, v = face_seen(world, start).center
    # Invert the pinhole model, as a controller would.
    daz = math.degrees(math.atan((W / 2 - u) / FX))
    delev = math.degrees(math.atan((H / 2 - v) / FY))
    centred = face_seen(world, HeadPose(start.pan + daz, start.tilt + delev))
    assert centred.center == pytest.approx((W / 2, H / 2), abs=1e-9)


def test_face_box_has_the_physical_size_of_a_face():
    for distance in (1.0, 2.0, 3.0):
        x1, y1, x2, y2 = face_seen(world_with_face(0.0, 0.0, distance), HeadPose(0, 0)).box
        assert x2 - x1 == pytest.approx(2 * FX * 0.08 / distance)
        assert y2 - y1 == pytest.approx(2 * FY * 0.105 / distance)
    near = face_seen(world_with_face(0.0, 0.0, 1.0), HeadPose(0, 0)).box
    assert 85 < near[2] - near[0] < 100  # about 92 px wide at a metre


def test_in_view_needs_the_centre_inside_the_image():
    world = world_with_face(40.0, 0.0, 1.5)
    assert not face_seen(world, HeadPose(0.0, 0.0)).in_view  # 40 > 29 degrees half-fov
    assert face_seen(world, HeadPose(15.0, 0.0)).in_view
    behind = face_seen(world_with_face(170.0, 0.0, 1.5), HeadPose(0.0, 0.0))
    assert not behind.in_view and behind.center[0] == -math.inf


def test_in_reach_flips_when_the_person_crosses_the_pan_limit():
    world = walk_scenario()
    pose = HeadPose(90.0, 0.0)
    reach = []
    for t in np.arange(0.0, 30.0, 0.05):
        world.t = float(t)
        reach.append(face_seen(world, pose).in_reach)
    flips = [round(0.05 * i, 2) for i in range(1, len(reach)) if reach[i] != reach[i - 1]]
    assert len(flips) == 2
    assert flips[0] == pytest.approx(LEAVES_REACH, abs=0.05)
    assert flips[1] == pytest.approx(RETURNS_TO_REACH, abs=0.05)


def test_walk_scenario_key_times_match_the_path():
    person = walk_scenario().people[0]
    assert person.name == ASTRONAUT
    assert WALK_START == 4.0
    assert person.at(0.0).azimuth == person.at(WALK_START).azimuth == 5.0
    assert person.at(WALK_START + 0.1).azimuth < 5.0
    # 45 -> 125 over 17..20 s crosses 90 at 17 + 3 * 45/80;
    # 125 -> 50 over 23..27 s crosses it at 23 + 4 * 35/75.
    assert LEAVES_REACH == pytest.approx(17.0 + 3.0 * 45.0 / 80.0)
    assert RETURNS_TO_REACH == pytest.approx(23.0 + 4.0 * 35.0 / 75.0)
    assert person.at(LEAVES_REACH).azimuth == pytest.approx(90.0)
    assert person.at(RETURNS_TO_REACH).azimuth == pytest.approx(90.0)
    assert WALK_PATH[-1] == Waypoint(27.0, 50.0, 2.0, 1.6)


def test_walk_scenario_leaves_the_view_even_at_full_pan():
    world = walk_scenario()
    for t in (20.0, 21.5, 23.0):
        world.t = t
        face = face_seen(world, HeadPose(90.0, 3.0))
        assert not face.in_view and not face.in_reach
        assert face.box[2] < 0  # the whole face is beyond the left edge


def test_poster_is_a_fixed_face_with_its_own_truth():
    world = poster_scenario()
    seen = []
    for t in (0.0, 6.0, 11.0, 30.0):
        world.t = t
        faces = {f.name: f for f in world.truth(HeadPose(20.0, 5.0), W, H, FOV)}
        assert faces[POSTER_NAME].is_poster and not faces[ASTRONAUT].is_poster
        seen.append(faces[POSTER_NAME].center)
    assert len(set(seen)) == 1  # it never moves
    person = world.people[1]
    azimuths = [person.at(t).azimuth for t in np.arange(0.0, 21.0, 0.5)]
    # The person walks past the poster's azimuth and back again.
    assert min(azimuths) < POSTER_PLACE.azimuth < max(azimuths)
    assert azimuths[0] == azimuths[-1]


def test_add_poster_adds_a_truth_entry():
    world = World()
    world.add_poster(astronaut_face(), azimuth=-10.0, elevation=3.0, distance_m=2.0)
    (face,) = world.truth(HeadPose(-10.0, 3.0), W, H, FOV)
    assert face.name == "poster" and face.is_poster and face.in_view
    assert face.center == pytest.approx((W / 2, H / 2))


@pytest.mark.parametrize("azimuth, elevation", [(0.0, 0.0), (0.0, 8.0), (-25.0, 0.0), (30.0, 0.0)])
def test_a_faces_3d_position_projects_where_its_truth_is(azimuth, elevation):
    world = world_with_face(azimuth, elevation, 1.8)
    (person,) = world.people
    face = world.face_position(person)
    assert np.linalg.norm(face) == pytest.approx(1.8)
    camera = Pinhole.from_fov(W, H, FOV)
    (u,), (v,) = camera.project((head_rotation(HeadPose(0.0, 0.0)) @ face)[None])
    assert (u, v) == pytest.approx(face_seen(world, HeadPose(0.0, 0.0)).center)


def test_people_stand_on_the_rooms_floor_facing_the_head_and_posters_have_no_body():
    world = poster_scenario(seed=1)
    poster_face, person = world.people
    assert world.body(poster_face) is None
    body = world.body(person)
    face = world.face_position(person)
    cylinders = [s for s in body.solids if isinstance(s, Cylinder)]
    assert min(c.z0 for c in cylinders) == world.room.floor_z  # the legs reach the floor
    # turned to face the head: each cylinder's facing points back to the origin
    for c in cylinders:
        assert np.dot(c.facing, -face[:2] / np.linalg.norm(face[:2])) == pytest.approx(1.0)
    world.t = 6.0  # she walked on: her body went with her
    assert world.body(person).solids[0].centre == pytest.approx(world.face_position(person))
