"""The simulated depth camera sees the room and each person: where the world puts them, as
tall as they stand, registered with the colour camera, noisy as the table, recorded."""

import numpy as np
import pytest

from app.recording import Recorder, RecordingDepthCamera, read_recording
from app.replay import ReplayDepthCamera
from app.tabletop import make_table_scene
from geometry import Pinhole
from hardware.protocols import HeadPose
from hardware.sim.bodies import HEAD_RADII_M, Room
from hardware.sim.camera import SimulatedCamera
from hardware.sim.depth import (
    FLOOR_RGB,
    MAX_RANGE_M,
    WALL_RGB,
    SimulatedDepthCamera,
    head_rotation,
)
from hardware.sim.panorama import _RoomPainter
from hardware.sim.scenarios import (
    POSTER_NAME,
    POSTER_PLACE,
    astronaut,
    poster_scenario,
    second_person,
    walk_scenario,
)
from hardware.sim.world import Waypoint, World
from perception.pointcloud import Cloud
from perception.segmentation import object_in_front, segment

COLOUR = Pinhole.from_fov(640, 480, (58.0, 45.0))
SEEDS = (0, 1, 2)
# (azimuth, elevation, distance) of a face, and a head pose that sees it head to foot
PLACES = [
    ((0.0, 2.0, 2.2), HeadPose(0.0, -12.0)),
    ((15.0, 4.0, 1.6), HeadPose(5.0, -15.0)),
    ((-20.0, 0.0, 2.0), HeadPose(-5.0, -10.0)),
]


def world_with_person(seed: int, place: tuple[float, float, float]) -> World:
    world = World(seed=seed)
    world.add_person(astronaut([Waypoint(0.0, *place)]))
    return world


def capture(world: World, pose: HeadPose, noise: bool = True, seed: int = 0, table=None):
    camera = SimulatedDepthCamera(table, lambda: pose, world=world, noise=noise, seed=seed)
    camera.open()
    return camera.read()


def in_world(points: np.ndarray, pose: HeadPose) -> np.ndarray:
    """Camera-frame points (N x 3) in the head's world frame (x forward, y left, z up)."""
    return points @ head_rotation(pose)  # R^T p


def measured(frame) -> np.ndarray:
    points = frame.points.reshape(-1, 3)
    return points[np.isfinite(points[:, 2])]


def person_points(world: World, points_world: np.ndarray, person) -> np.ndarray:
    """The points standing off the floor within half a metre of the person's axis: in
    these worlds nothing else is there (walls are farther than that behind them)."""
    face = world.face_position(person)
    across = np.hypot(points_world[:, 0] - face[0], points_world[:, 1] - face[1])
    return (across < 0.5) & (points_world[:, 2] > world.room.floor_z + 0.03)


def head_cluster(points_world: np.ndarray, person: np.ndarray) -> np.ndarray:
    """The top 24 cm of a person's points: where a head region is looked for."""
    top = points_world[person, 2].max()
    return person & (points_world[:, 2] > top - 2 * HEAD_RADII_M[2])


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("place, pose", PLACES)
def test_a_person_stands_in_depth_where_the_world_puts_them_and_as_tall(seed, place, pose):
    world = world_with_person(seed, place)
    (person,) = world.people
    points = in_world(measured(capture(world, pose, seed=seed)), pose)
    mine = person_points(world, points, person)
    assert mine.sum() > 5000
    # as tall as the world says: the top of the head above the floor
    top = points[mine, 2].max() - world.room.floor_z
    assert abs(top - world.body(person).height_m) < 0.05
    # legs reach the floor: the lowest body points are just above it
    assert points[mine, 2].min() - world.room.floor_z < 0.06
    # the head's points sit round the face's centre: across the line of sight within
    # 3 cm, along it in front of the centre by less than the head's depth
    face = world.face_position(person)
    offset = points[head_cluster(points, mine)].mean(axis=0) - face
    sight = face / np.linalg.norm(face)
    along = offset @ sight
    assert np.linalg.norm(offset - along * sight) < 0.03
    assert -HEAD_RADII_M[0] < along < 0.0


def test_people_move_in_depth_with_their_paths():
    world = walk_scenario()
    (person,) = world.people
    pose = HeadPose(0.0, -10.0)
    heads = []
    for t in (0.0, 5.5):  # standing at azimuth 5, then walking past azimuth -20
        world.t = t
        points = in_world(measured(capture(world, pose)), pose)
        heads.append(points[head_cluster(points, person_points(world, points, person))])
        face = world.face_position(person)
        assert np.linalg.norm(heads[-1].mean(axis=0)[1:] - face[1:]) < 0.1
    assert np.mean(heads[1][:, 1]) < np.mean(heads[0][:, 1]) - 0.3  # moved right


def test_two_people_each_have_a_body_and_the_nearer_hides_the_farther():
    world = World(seed=1)
    near = world.add_person(astronaut([Waypoint(0.0, 0.0, 2.0, 1.6)]))
    far = world.add_person(second_person([Waypoint(0.0, 0.5, 2.5, 2.6)]))
    pose = HeadPose(0.0, -12.0)
    points = in_world(measured(capture(world, pose, noise=False)), pose)
    # nothing of the farther one's head shows through the nearer one's head
    ahead = np.linalg.norm(points - world.face_position(far), axis=1) < 0.1
    assert not ahead.any()
    world.people.remove(near)
    points = in_world(measured(capture(world, pose, noise=False)), pose)
    assert (np.linalg.norm(points - world.face_position(far), axis=1) < 0.13).sum() > 200


@pytest.mark.parametrize("seed", SEEDS)
def test_the_floor_is_a_plane_at_the_rooms_floor_height(seed):
    world = World(seed=seed)
    pose = HeadPose(0.0, -30.0)
    frame = capture(world, pose, seed=seed)
    is_floor = np.all(frame.colors == FLOOR_RGB, axis=-1)
    floor = in_world(frame.points[is_floor], pose)
    assert len(floor) > 100_000
    centre = floor.mean(axis=0)
    _, _, vt = np.linalg.svd(floor - centre, full_matrices=False)
    normal = vt[2] * np.sign(vt[2][2])
    assert np.degrees(np.arccos(normal[2])) < 0.5
    assert abs(centre @ normal - world.room.floor_z) < 0.005
    # within noise: no point farther from the plane than 5 sigma of its range
    ranges = np.linalg.norm(floor, axis=1)
    assert np.all(np.abs((floor - centre) @ normal) < 5 * (0.0012 + 0.0019 * (ranges - 0.4) ** 2))


def test_the_room_is_the_one_the_colour_camera_paints():
    for seed in SEEDS:
        painter = _RoomPainter(np.random.default_rng([seed, 0x9A7]))
        room = Room.of_seed(seed)
        assert [w.distance for w in painter.walls] == [
            room.front_m,
            room.left_m,
            room.back_m,
            room.right_m,
        ]
        assert (painter.eye, painter.ceiling) == (room.floor_below_m, room.ceiling_m)
        assert World(seed=seed).room == room


def test_a_poster_is_flat_on_its_wall():
    world = poster_scenario(seed=2)  # the person walking past is out of view at t = 0
    pose = HeadPose(POSTER_PLACE.azimuth, POSTER_PLACE.elevation)
    frame = capture(world, pose, noise=False)
    points = measured(frame)
    walls = in_world(points, pose)
    room = world.room
    # every point lies on the box of the room: nothing stands in front of a wall
    on_a_wall = np.min(
        np.abs(
            np.stack(
                [
                    walls[:, 0] - room.front_m,
                    walls[:, 1] - room.left_m,
                    walls[:, 0] + room.back_m,
                    walls[:, 1] + room.right_m,
                    walls[:, 2] - room.floor_z,
                    walls[:, 2] - room.floor_z - room.ceiling_m,
                ]
            )
        ),
        axis=0,
    )
    assert np.all(on_a_wall < 1e-3)
    # where the poster's face is, the depth camera sees the wall behind its painted distance
    (poster,) = [p for p in world.people if p.name == POSTER_NAME]
    u, v = Pinhole().project(np.array([[0.0, 0.0, 1.0]]))
    centre = frame.points[int(v[0]), int(u[0])]
    assert np.linalg.norm(centre) > np.linalg.norm(world.face_position(poster)) + 0.3


@pytest.mark.parametrize("place, pose", PLACES)
def test_a_persons_head_in_depth_lands_on_their_face_in_the_colour_image(place, pose):
    world = world_with_person(0, place)
    (person,) = world.people
    world.head.open()
    world.head.move_to(pose)
    for _ in range(100):
        world.step(0.05)
    pose = world.head.pose_exact()
    points = measured(capture(world, pose))
    points_world = in_world(points, pose)
    head = head_cluster(points_world, person_points(world, points_world, person))
    # the sensors share the head's centre and rotation: a depth camera-frame point is the
    # colour camera's too, projected through the colour camera's own intrinsics
    u, v = COLOUR.project(points[head].mean(axis=0)[None])
    (truth,) = SimulatedCamera(world).truth()
    x1, y1, x2, y2 = truth.box
    assert x1 < u[0] < x2 and y1 < v[0] < y2
    # and the colour image shows skin there, not the room
    image = SimulatedCamera(world, noise_sigma=0.0, lighting_drift=0.0).render(pose)
    panorama_only = SimulatedCamera(World(seed=0), noise_sigma=0.0, lighting_drift=0.0)
    assert np.any(image[int(v[0]), int(u[0])] != panorama_only.render(pose)[int(v[0]), int(u[0])])


def test_noise_on_people_and_the_room_is_the_tables():
    world = world_with_person(0, (0.0, 2.0, 2.0))  # behind the table's far edge
    world.table = make_table_scene()
    pose = HeadPose(0.0, -20.0)
    noisy = capture(world, pose, table=world.table, seed=5)
    exact = capture(world, pose, table=world.table, noise=False)
    z, true_z = noisy.points[..., 2], exact.points[..., 2]
    residual = (z - true_z) / (0.0012 + 0.0019 * (true_z - 0.4) ** 2)
    groups = {
        "table": np.all(exact.colors == world.table.table_rgb, axis=-1),
        "clothes": np.all(exact.colors == world.people[0].clothing_bgr[::-1], axis=-1),
        "walls and floor": np.all(exact.colors == WALL_RGB, axis=-1)
        | np.all(exact.colors == FLOOR_RGB, axis=-1),
    }
    for name, where in groups.items():
        r = residual[where & np.isfinite(true_z)]
        assert len(r) > 5000, name
        assert abs(r.mean()) < 0.05, name
        assert 0.95 < r.std() < 1.05, name


def test_nothing_beyond_the_range_returns():
    world = World(seed=0)
    pose = HeadPose(0.0, 0.0)
    exact = capture(world, pose, noise=False)
    near = SimulatedDepthCamera(None, lambda: pose, world=world, noise=False, max_range_m=2.0)
    near.open()
    cut = near.read().points[..., 2]
    assert np.all(np.isnan(cut[exact.points[..., 2] > 2.0]))
    within = exact.points[..., 2] <= 2.0
    assert np.array_equal(cut[within], exact.points[..., 2][within])
    # a long room's far wall is out of reach at the default range: no depth, no colour
    long_room = World(room=Room(6.0, 2.5, 2.5, 2.5, 1.2, 2.7))
    frame = capture(long_room, pose, noise=False)
    z = frame.points[..., 2]
    assert np.isnan(z).sum() > 10_000
    assert np.nanmax(z) <= MAX_RANGE_M
    assert np.array_equal(np.isnan(z), np.all(frame.colors == 0, axis=-1))


def test_frames_are_organised_clouds_of_the_sensors_resolution():
    frame = capture(walk_scenario(), HeadPose(0.0, -10.0))
    assert frame.points.shape == (480, 640, 3) and frame.points.dtype == np.float32
    assert frame.colors.shape == (480, 640, 3) and frame.colors.dtype == np.uint8
    cloud = Cloud(frame.points.reshape(-1, 3), frame.colors.reshape(-1, 3), width=640, height=480)
    assert cloud.organised and cloud.valid().sum() > 0.99 * len(cloud)


def test_the_same_seed_gives_the_same_frames():
    world = walk_scenario(seed=1)
    pose = HeadPose(10.0, -10.0)
    a, b = capture(world, pose, seed=3), capture(world, pose, seed=3)
    other = capture(world, pose, seed=4)
    assert np.array_equal(a.points, b.points, equal_nan=True)
    assert np.array_equal(a.colors, b.colors)
    assert not np.array_equal(a.points, other.points, equal_nan=True)


def test_what_is_this_still_finds_the_mug_with_the_room_and_a_person_in_view():
    world = walk_scenario()  # she stands at azimuth 5, 1.5 m away: her body shows above the table
    world.table = make_table_scene()
    frame = capture(world, HeadPose(0.0, -25.0), table=world.table)
    cloud = Cloud(frame.points.reshape(-1, 3), frame.colors.reshape(-1, 3), width=640, height=480)
    front = object_in_front(segment(cloud))
    colours, counts = np.unique(cloud.colors[front.indices], axis=0, return_counts=True)
    assert tuple(colours[counts.argmax()]) == world.table.objects[0].rgb  # the mug


def test_people_frames_round_trip_through_a_recording_and_its_replay(tmp_path):
    world = walk_scenario()
    pose = HeadPose(0.0, -10.0)
    # a short range, so the far walls have no depth
    camera = SimulatedDepthCamera(
        None, lambda: pose, now=lambda: world.t, world=world, max_range_m=2.5
    )
    recorder = Recorder(tmp_path / "rec", {}, {}, 15.0)
    recording_camera = RecordingDepthCamera(camera, recorder)
    recording_camera.open()
    live = []
    for t in (0.0, 5.0, 6.0):
        world.t = t
        live.append(recording_camera.read())
    recorder.close(world.t)
    size = (tmp_path / "rec" / "depth" / "000000.npz").stat().st_size
    assert size < 5_000_000  # uncompressed points and colours: 3.7 + 0.9 MB
    replay = ReplayDepthCamera(read_recording(tmp_path / "rec"))
    replay.open()
    for frame in live:
        again = replay.read()
        assert np.isnan(frame.points).any()
        assert np.array_equal(again.points, frame.points, equal_nan=True)
        assert np.array_equal(again.colors, frame.colors)
        assert (again.t, again.index) == (frame.t, frame.index)
