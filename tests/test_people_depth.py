"""People in depth: ground, clusters, sub-clusters, fallbacks, bad input, tracks, real frames."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from geometry import Pinhole
from perception.people_depth import GroundPrior, PeopleSettings, cloud_from_depth, detect_people
from perception.people_scenes import Figure, Room, render
from perception.person_tracks import PersonTracks
from perception.pointcloud import Cloud, CloudError

SET = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "people_rgbd"
FRAMES = SET / "uc3m_vision_utils" / "data" / "images"
needs_set = pytest.mark.skipif(
    not FRAMES.is_dir(), reason=f"the people_rgbd data set is not at {FRAMES.resolve()}"
)


def where(person) -> tuple[float, float]:
    """x and z of a person's ground point: the sensor is level in x, z is straight ahead."""
    return person.ground_point[0], person.ground_point[2]


def test_two_people_on_the_floor_are_found_where_they_stand_with_their_heights():
    room = Room((Figure(-0.8, 3.0, 1.80), Figure(0.7, 3.5, 1.10)))  # one crouching
    scene = detect_people(render(room, seed=1))
    assert scene.ground.fitted
    assert scene.ground.plane.d == pytest.approx(1.2, abs=0.03)  # the sensor's height
    assert len(scene.people) == 2
    near, far = scene.people  # nearest first
    # the ground point is under the visible surface's centroid, a little in front of the body
    assert where(near) == pytest.approx((-0.8, 3.0), abs=0.15)
    assert where(far) == pytest.approx((0.7, 3.5), abs=0.15)
    assert near.height_m == pytest.approx(1.80, abs=0.05)
    assert far.height_m == pytest.approx(1.10, abs=0.05)
    # the head region is the top of the person, and its box the top of the person's box
    assert near.head_centre[1] < near.centroid[1] - 0.5  # y points down
    assert near.head_box.y1 == pytest.approx(near.box.y1, abs=3)
    assert near.head_box.height < near.box.height / 3
    assert near.hog_score is None and near.confidence == 0.5  # no colour: depth alone


def test_people_side_by_side_joined_by_an_arm_are_split_at_their_heads():
    arm = (0.0, 1.4, 3.0, 0.5, 0.08, 0.08)  # over both shoulders
    room = Room((Figure(-0.35, 3.0, 1.80), Figure(0.35, 3.0, 1.62)), blocks=(arm,))
    cloud = render(room)
    people = detect_people(cloud).people
    assert len(people) == 2
    left, right = sorted(people, key=lambda p: p.ground_point[0])
    assert left.height_m == pytest.approx(1.80, abs=0.05)
    assert right.height_m == pytest.approx(1.62, abs=0.05)
    # without the sub-clustering (heads never far enough apart) they are one cluster
    merged = detect_people(cloud, settings=PeopleSettings(head_separation_m=10.0)).people
    assert len(merged) == 1


def test_a_poster_on_the_wall_or_a_board_in_front_of_it_is_no_person():
    poster = ((0.0, 1.4, 0.6, 0.9),)
    assert detect_people(render(Room(posters=poster))).people == ()
    board = Room(posters=((0.0, 1.2, 0.5, 1.5),), poster_depth_m=0.5)  # 1.5 m tall, flat
    assert detect_people(render(board)).people == ()
    # and a person in front of the same wall is still found
    room = replace(board, figures=(Figure(0.9, 3.0, 1.7),))
    assert len(detect_people(render(room)).people) == 1


def test_a_box_of_furniture_standing_on_the_floor_is_no_person_in_colour():
    chair = Room(blocks=((0.3, 0.45, 2.5, 0.5, 0.9, 0.5),), wall_z_m=None)
    scene = detect_people(render(chair, colors=True))
    assert scene.people == ()
    assert len(scene.rejected) == 1 and scene.rejected[0].hog_score < 0


def test_a_person_beyond_the_sensors_range_is_not_looked_for():
    # a Kinect 1's depth past 4.5 m is too coarse for a person's shape (a curtain at 5 m
    # passed HOG in uc3m's david_arnaud1)
    def found(z):
        return detect_people(render(Room((Figure(0.0, z, 1.75),), wall_z_m=6.5))).people

    (near,) = found(4.0)
    assert near.height_m == pytest.approx(1.75, abs=0.06)
    assert found(5.0) == ()


def test_a_person_whose_feet_are_hidden_is_not_seen_standing():
    # a low box 0.4 m high in front of the left person hides them up to about 0.3 m
    box = (0.0, 0.2, 2.5, 0.8, 0.4, 0.2)
    room = Room((Figure(0.0, 3.0, 1.75), Figure(1.0, 3.0, 1.7)), blocks=(box,))
    hidden, seen = sorted(detect_people(render(room)).people, key=lambda p: p.ground_point[0])
    assert seen.standing and not hidden.standing  # so HOG must vouch for it on its own
    assert hidden.height_m == pytest.approx(1.75, abs=0.06)  # its height is still its crown's


def test_without_a_floor_in_view_the_floor_is_assumed_below_the_lowest_points():
    room = Room((Figure(0.0, 2.5, 1.7),), floor=False, wall_z_m=None)
    scene = detect_people(render(room))
    assert not scene.ground.fitted
    assert scene.ground.plane.normal == pytest.approx((0.0, -1.0, 0.0))  # the camera's up
    (person,) = scene.people
    # the feet are out of view: the height is the person's extent in view
    lowest = np.nanmax(render(room).points[:, 1])
    assert person.height_m == pytest.approx(lowest - np.nanmin(render(room).points[:, 1]), abs=0.1)


def test_a_steeply_tilted_sensor_finds_the_floor_with_the_head_pose_as_prior():
    room = Room((), tilt_deg=50.0, sensor_height_m=1.5)
    cloud = render(room)
    assert not detect_people(cloud).ground.fitted  # 50 degrees off the camera's up
    tilt = np.radians(50.0)
    up = (0.0, -np.cos(tilt), -np.sin(tilt))  # the level frame's up in the sensor frame
    scene = detect_people(cloud, GroundPrior(normal=up, height_m=1.5))
    assert scene.ground.fitted
    assert scene.ground.plane.d == pytest.approx(1.5, abs=0.03)
    assert np.dot(scene.ground.plane.normal, up) > np.cos(np.radians(2))


@pytest.mark.parametrize("value", [0.0, np.nan])
def test_a_depth_frame_of_all_zeros_or_nan_is_refused_in_words(value):
    cloud = cloud_from_depth(np.full((480, 640), value), Pinhole())
    with pytest.raises(CloudError, match="no measured points"):
        detect_people(cloud)


def test_a_depth_image_of_the_wrong_size_or_without_intrinsics_is_refused_in_words():
    with pytest.raises(CloudError, match="depth image is 320x240 but the camera's intrinsics"):
        cloud_from_depth(np.ones((240, 320)), Pinhole())
    with pytest.raises(CloudError, match="no camera intrinsics"):
        cloud_from_depth(np.ones((480, 640)), None)
    with pytest.raises(CloudError, match="colour image is 320x240"):
        cloud_from_depth(np.ones((480, 640)), Pinhole(), np.zeros((240, 320, 3), np.uint8))


def test_an_unorganised_cloud_is_refused_in_words():
    with pytest.raises(CloudError, match="needs an organised cloud"):
        detect_people(Cloud(np.random.default_rng(0).random((1000, 3))))


def test_tracks_keep_their_ids_as_people_walk_and_through_a_short_occlusion():
    tracks = PersonTracks()
    ids = []
    for frame in range(12):
        walk = Figure(-0.5 + 0.05 * frame, 3.0, 1.8)
        figures = (walk, Figure(0.9, 3.5, 1.6)) if not 6 <= frame < 9 else (walk,)
        true = tracks.step(detect_people(render(Room(figures), seed=frame)).people)
        ids.append(sorted(t.id for t in true))
    # depth alone gains v' = 1.5 a frame: true (k >= 5) from the 4th frame on
    assert ids[:3] == [[], [], []]
    assert ids[3:8] == [[1, 2]] * 5  # the still person, hidden from frame 6, is kept 2 frames
    assert ids[8] == [1]  # k fell below kmin: not reported, but still tracked
    assert ids[9:] == [[1, 2]] * 3  # back, with the same id
    assert max(t.id for t in tracks.tracks_) == 2


def test_a_detection_seen_once_never_becomes_a_track():
    tracks = PersonTracks()
    person = detect_people(render(Room((Figure(0.0, 3.0, 1.7),)))).people
    tracks.step(person)
    for _ in range(3):
        assert tracks.step(()) == []
    assert tracks.tracks_ == []  # k = 1.5, then c' = -3: dropped


@needs_set
@pytest.mark.parametrize(
    ("frame", "found", "false"),
    [("david_arnaud1", 1, 0), ("david_arnaud2", 2, 0), ("david_arnaud3", 2, 0)],
)
def test_the_two_men_posing_are_two_people(frame, found, false):
    from app.people_eval import score_frame, stated_heights
    from app.rgbd_frames import find_calibration, read_frame

    data = read_frame(FRAMES / "depth" / frame)
    camera = find_calibration(FRAMES, 640, 480)
    result = score_frame(data, camera, stated_heights(FRAMES), PeopleSettings(), frame)
    assert len(result.truth) == 2
    # as measured: both men matched but in david_arnaud1, where the bent man fails HOG.
    # No false positive: david_arnaud1's curtain and fan 5 m back are beyond the range,
    # and david_arnaud3's office chair with a jacket, its legs hidden behind the man's,
    # is not seen standing and fails HOG's own boundary
    assert (len(result.matches), len(result.people) - len(result.matches)) == (found, false)
    assert min(result.mask_iou) > 0.9


@needs_set
def test_the_empty_lab_has_no_people_and_standing_heights_are_within_3_cm():
    from app.rgbd_frames import find_calibration, read_frame

    camera = find_calibration(FRAMES, 640, 480)

    def people(name):
        frame = read_frame(FRAMES / name)
        return detect_people(cloud_from_depth(frame.depth_m, camera, frame.rgb)).people

    assert people("depth/empty_lab") == ()  # Maggie the robot, a chair, a coat
    for name in ("height01", "height02", "height03", "height12", "height14"):  # standing
        (person,) = people(f"height/{name}")
        assert person.height_m == pytest.approx(1.52, abs=0.03), name
