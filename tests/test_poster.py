"""A face on a poster and a walking person: the followed estimate never jumps to the poster."""

from geometry import Pinhole
from hardware.frame_feed import FrameFeed
from hardware.protocols import HeadPose
from hardware.sim import POSTER_NAME, SimulatedCamera, SimulatedHead, poster_scenario
from perception.face_detector import FaceDetector
from states.follow_face import FollowFace

FPS = 30.0
SECONDS = 12.0  # the person walks from azimuth -30 past the poster (azimuth 20) to 40


def test_followed_face_never_jumps_to_the_poster_while_the_person_is_visible():
    world = poster_scenario(seed=0)
    # The person says "follow me" facing the head, the poster out of view at first.
    world.head = SimulatedHead(start=HeadPose(-30.0, 2.0))
    camera = SimulatedCamera(world)
    camera.open()
    head = world.head
    head.open()
    head.set_torque(True)
    follow = FollowFace(
        head,
        Pinhole.from_fov(camera.width, camera.height, camera.fov_deg),
        FaceDetector(),
        FrameFeed().subscribe(),
    )
    followed = poster_seen = 0
    for _ in range(int(SECONDS * FPS)):
        world.step(1.0 / FPS)
        truths = {t.name: t for t in camera.truth()}
        step = follow.step(camera.read())
        person = next(t for n, t in truths.items() if n != POSTER_NAME)
        poster = truths[POSTER_NAME]
        poster_seen += poster.in_view
        if step.track is None or not person.in_view:
            continue
        followed += 1
        # Nearer the person than the poster, and on the person's face box grown by its size
        # (the two can overlap in the image as the person walks in front of the poster).
        cx, cy = step.track.box.center
        to_person = _distance((cx, cy), person.center)
        assert to_person < _distance((cx, cy), poster.center), f"on the poster at t={step.t}"
        x1, y1, x2, y2 = person.box
        assert to_person <= max(x2 - x1, y2 - y1), f"off the person at t={step.t}"
    # The scene did test something: the person was followed with the poster in view.
    assert followed > 0.8 * SECONDS * FPS
    assert poster_seen > FPS


def _distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    return ((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2) ** 0.5


def test_a_follow_step_carries_the_names_the_recogniser_gave_its_tracks():
    """What the dashboard and ROS 2 show as a face's name: asked once per track."""
    world = poster_scenario(seed=0)
    world.head = SimulatedHead(start=HeadPose(-30.0, 2.0))
    camera = SimulatedCamera(world)
    camera.open()
    world.head.open()
    asked = []

    def name_of(track_id, image, box):
        asked.append(track_id)
        return "Anna"

    follow = FollowFace(
        world.head,
        Pinhole.from_fov(camera.width, camera.height, camera.fov_deg),
        FaceDetector(),
        FrameFeed().subscribe(),
        name_of=name_of,
    )
    for _ in range(int(FPS)):
        world.step(1.0 / FPS)
        step = follow.step(camera.read())
    assert step.track is not None
    assert (step.track.track_id, "Anna") in step.names
    assert len(asked) == len(set(asked))  # a named track is not asked again
