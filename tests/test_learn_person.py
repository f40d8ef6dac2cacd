"""LearnPerson in the simulated world: enrolls from one confirmed face, cancel adds nothing."""

import threading

import pytest

from facedb import FaceDB
from hardware.frame_feed import FrameFeed
from hardware.sim import SimulatedCamera, World, walk_scenario
from hardware.sim.scenarios import WALK_PATH, astronaut, second_person
from hardware.sim.world import Waypoint
from perception.face_detector import FaceDetector
from perception.recognizer import FaceRecognizer
from states.learn_person import Identifier, LearnPerson, LearnSettings, who_am_i

FPS = 30.0


def drive(world, activity, until_t=3.9, cancel_at=None):
    """Publish frames of `world` to the activity's feed in lockstep until it returns."""
    feed = activity.feed
    camera = SimulatedCamera(world)
    camera.open()
    cancelled = threading.Event()
    thread = threading.Thread(target=activity.run, args=(cancelled,))
    thread.start()
    while thread.is_alive() and world.t < until_t:
        if cancel_at is not None and world.t >= cancel_at:
            cancelled.set()
        feed.publish(camera.read())
        world.step(1.0 / FPS)
    if not activity.frames.closed:  # frames ran out before it finished collecting
        cancelled.set()
    thread.join(30)
    return activity.result


def learner(db, name="Astronaut", images=20, **kwargs):
    feed = FrameFeed(lockstep=True)
    activity = LearnPerson(
        name, db, FaceDetector(), feed.subscribe(), settings=LearnSettings(images=images), **kwargs
    )
    activity.feed = feed
    return activity


def frames_of(world, times):
    camera = SimulatedCamera(world)
    camera.open()
    out = []
    for t in times:
        world.t = t
        out.append(camera.read())
    return out


@pytest.fixture(scope="module")
def enrolled(tmp_path_factory):
    db = FaceDB(tmp_path_factory.mktemp("data"))
    result = drive(walk_scenario(0), learner(db, images=50))
    return db, result


def test_learn_person_collects_50_crops_of_the_standing_person_and_stores_them(enrolled):
    db, result = enrolled
    assert result.added and result.images == 50
    assert [(p.name, p.images) for p in db.people()] == [("Astronaut", 50)]
    assert db.model_info()["people"] == 1


def test_who_am_i_names_the_enrolled_person_and_says_when_no_face_is_seen(enrolled):
    _, result = enrolled
    detector = FaceDetector()
    answer = who_am_i(frames_of(walk_scenario(1), [4.0, 4.1, 4.2]), detector, result.recognizer)
    assert answer.sentence() == "You are Astronaut."
    empty = World(seed=0)
    assert who_am_i(frames_of(empty, [0.0, 0.1]), detector, result.recognizer).sentence() == (
        "I can't see a face."
    )


def test_a_stranger_is_not_named_after_the_enrolled_person(enrolled, tmp_path):
    _, result = enrolled
    world = World(seed=0)
    world.add_person(second_person([WALK_PATH[0]]))
    answer = who_am_i(frames_of(world, [0.0, 0.2, 0.4]), FaceDetector(), result.recognizer)
    assert answer.sentence() == "I don't know you yet."


def test_stop_during_enrollment_adds_nothing(tmp_path):
    db = FaceDB(tmp_path)
    result = drive(walk_scenario(0), learner(db, images=50), cancel_at=1.0)
    assert not result.added and 0 < result.images < 50
    assert db.people() == []


def test_frames_with_two_faces_give_no_crops(tmp_path):
    db = FaceDB(tmp_path)
    world = World(seed=0)
    world.add_person(astronaut([Waypoint(0.0, 12.0, 2.0, 1.5)]))
    world.add_person(second_person([Waypoint(0.0, -8.0, 2.0, 1.5)]))
    result = drive(world, learner(db), until_t=1.5)
    assert result.images == 0 and not result.added and db.people() == []


def test_identifier_keeps_a_tracks_name_through_failed_recognitions():
    ident = Identifier(FaceRecognizer())
    for _ in range(5):
        ident.vote("track-1", "Anna")
    for _ in range(2):
        assert ident.vote("track-1", "Unknown") == "Anna"
    for _ in range(6):
        ident.vote("track-1", "Unknown")
    assert ident.name_of("track-1") == "Unknown"
    assert ident.name_of("track-2") == "Unknown"
