"""Every transition of Eva's state chart, on real adapters: an image-folder camera,
the simulated servo head and the transcript speaker."""

import threading
import time

import cv2
import numpy as np
import pytest

from hardware.fixed_head import FixedHead
from hardware.frame_feed import FrameFeed
from hardware.opencv_camera import OpenCVCamera
from hardware.protocols import Frame
from hardware.sim.head import SimulatedHead
from hardware.speaker import TranscriptSpeaker
from speech.commands import command_language, english
from states.chart import EvaChart
from states.replies import NOT_UNDERSTOOD
from states.robot import Robot


@pytest.fixture
def image_folder(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        cv2.imwrite(str(folder / f"{i:03d}.png"), rng.integers(0, 255, (480, 640, 3), np.uint8))
    return folder


def make_robot(source, head=None):
    return Robot(
        camera=OpenCVCamera(str(source)),
        head=head or SimulatedHead(),
        speaker=TranscriptSpeaker(stream=open("/dev/null", "w")),
        frames=FrameFeed(lockstep=False),
    )


def chart_language():
    return english(answers=True)


def say(chart, text):
    language = chart_language()
    chart.send("command", intent=language.parse(text), text=text)


def wait_until(predicate, timeout=3.0):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.005)
    return predicate()


def test_start_checks_devices_then_waits_in_main(image_folder):
    chart = EvaChart(make_robot(image_folder))
    assert chart.visited == ["start", "main"]
    assert chart.problems == []


def test_start_names_the_failing_device_and_ends(tmp_path):
    chart = EvaChart(make_robot(tmp_path / "no-such-camera"))
    assert chart.visited == ["start", "end"]
    assert chart.is_terminated
    assert len(chart.problems) == 1 and "camera" in chart.problems[0]


class _BrokenHead(SimulatedHead):
    """A head whose open raises what no device should (a damaged recorded file did)."""

    def open(self) -> None:
        raise KeyError("no such register")


def test_a_device_check_that_raises_the_unforeseen_still_ends_start_by_name(image_folder):
    """The chart turns an exception out of start into an event no transition takes: Eva
    started as if every device were ready."""
    chart = EvaChart(make_robot(image_folder, head=_BrokenHead()))
    assert chart.visited == ["start", "end"]
    assert chart.problems[0] == "head: KeyError: 'no such register'"


def test_a_cascade_file_that_is_no_xml_is_named_and_start_ends(image_folder, tmp_path):
    """OpenCV's parser raised SystemError on it, which no check caught: start went on."""
    from perception.face_detector import FaceDetector

    junk = tmp_path / "cascade.xml"
    junk.write_text("root:x:0:0:root:/root:/bin/bash\n")
    robot = make_robot(image_folder)
    robot.detector = FaceDetector(cascade=str(junk))
    chart = EvaChart(robot)
    assert chart.visited == ["start", "end"]
    assert (
        chart.problems[0]
        == f"face detector: face cascade {str(junk)!r}: {junk} is not a cascade file"
    )


def test_hello_is_answered_and_returns_to_main(image_folder):
    chart = EvaChart(make_robot(image_folder))
    say(chart, "hello eva")
    assert chart.visited[-2:] == ["response", "main"]
    assert chart.robot.speaker.transcript == ["Hello, I am Eva."]


def test_words_that_are_no_command_get_sorry(image_folder):
    chart = EvaChart(make_robot(image_folder))
    say(chart, "banana split")
    assert chart.robot.speaker.transcript == [NOT_UNDERSTOOD]
    assert chart.state_id == "main"


def test_follow_starts_activity_and_stop_preempts_it(image_folder):
    chart = EvaChart(make_robot(image_folder))
    say(chart, "follow me")
    assert chart.visited[-2:] == ["response", "follow_face"]
    assert chart.robot.speaker.transcript[-1] == "OK, I will follow you."
    activity_threads = [t for t in threading.enumerate() if "_run_sync_handler" in t.name]
    assert activity_threads
    say(chart, "stop")
    assert chart.visited[-2:] == ["response", "main"]
    assert chart.activity_returned_at is not None  # the activity had returned when send did
    assert chart.robot.speaker.transcript[-1] == "OK, I stopped."
    assert all(not t.is_alive() for t in activity_threads)


def test_stop_when_idle_says_so(image_folder):
    chart = EvaChart(make_robot(image_folder))
    say(chart, "stop")
    assert chart.robot.speaker.transcript == ["I am not doing anything."]


def test_any_command_preempts_following(image_folder):
    chart = EvaChart(make_robot(image_folder))
    say(chart, "follow me")
    say(chart, "how are you")
    assert chart.visited[-3:] == ["follow_face", "response", "main"]
    assert chart.robot.speaker.transcript[-1] == "I am fine, thank you."
    say(chart, "follow me")
    say(chart, "follow me")  # a second follow restarts the activity
    assert chart.visited[-2:] == ["response", "follow_face"]


def test_look_left_moves_the_head(image_folder):
    head = FixedHead()
    chart = EvaChart(make_robot(image_folder, head))
    say(chart, "look left")
    assert head.last_goal.pan > 0 and head.last_goal.tilt == 0
    say(chart, "look down")
    assert head.last_goal.tilt < 0


def test_goodbye_parks_turns_torque_off_and_ends(image_folder):
    head = SimulatedHead()
    chart = EvaChart(make_robot(image_folder, head))
    say(chart, "follow me")
    say(chart, "goodbye")
    assert chart.visited[-2:] == ["response", "end"]
    assert chart.is_terminated
    assert chart.robot.speaker.transcript[-1] == "Goodbye!"
    with pytest.raises(Exception, match="before open"):
        head.position()  # released


def test_unplugged_head_while_following_is_reported_and_eva_keeps_running(image_folder):
    head = SimulatedHead()
    robot = make_robot(image_folder, head)
    chart = EvaChart(robot)
    say(chart, "follow me")
    head.close()  # the servo cable comes out
    robot.frames.publish(robot.camera.read())
    assert wait_until(lambda: chart.state_id == "main")
    assert any("simulated head" in p for p in chart.problems)
    assert "problem with my simulated head" in robot.speaker.transcript[-1]
    say(chart, "hello")  # still answering
    assert robot.speaker.transcript[-1] == "Hello, I am Eva."


def make_robot_with_people(source, tmp_path):
    from facedb import FaceDB
    from states.people import People

    robot = make_robot(source)
    robot.people = People(FaceDB(tmp_path / "data"))
    return robot


def feed_frames(robot, until, timeout=5.0):
    """Publish faceless frames, as a live camera would, until `until()` holds."""
    deadline = time.monotonic() + timeout
    image = robot.camera.read().image
    index = 1000
    while not until() and time.monotonic() < deadline:
        index += 1
        robot.frames.publish(Frame(t=index / 30, image=image, index=index))
        time.sleep(0.01)
    return until()


def test_stop_during_learn_person_adds_nobody(image_folder, tmp_path):
    robot = make_robot_with_people(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "learn person Anna")
    assert chart.state_id == "learn_person"
    feed_frames(robot, lambda: False, timeout=0.3)  # frames without a face
    say(chart, "stop")
    assert chart.visited[-3:] == ["learn_person", "response", "main"]
    assert robot.people.names() == []


def test_a_name_eva_cannot_take_is_refused_before_it_looks(image_folder, tmp_path):
    """It said "Please look at me, R2D2." and refused the name only after looking."""
    robot = make_robot_with_people(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "learn person R2D2")
    assert chart.state_id == "main" and "learn_person" not in chart.visited
    assert robot.speaker.transcript[-1].startswith("I cannot take that name:")
    assert robot.people.names() == []


def test_who_am_i_without_a_face_says_so(image_folder, tmp_path):
    robot = make_robot_with_people(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "who am i")
    assert chart.state_id == "who_am_i"
    assert feed_frames(robot, lambda: chart.state_id == "main")
    assert robot.speaker.transcript[-1] == "I can't see a face."
    assert chart.visited[-3:] == ["who_am_i", "response", "main"]


def test_words_that_are_no_command_leave_a_running_activity_its_frames(image_folder, tmp_path):
    """The library enters the state again on "say that again" (an internal self-transition)
    without leaving it; the chart subscribed anew there and closed the activity's frames, so
    learning said it saw no face well and "what is this" that its capture was cancelled."""
    robot = make_robot_with_people(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "who am i")
    frames = chart._frames
    say(chart, "blah blah")
    assert robot.speaker.transcript[-1] == NOT_UNDERSTOOD
    assert chart._frames is frames and chart.visited.count("who_am_i") == 1
    assert feed_frames(robot, lambda: chart.state_id == "main")
    assert robot.speaker.transcript[-1] == "I can't see a face."  # its own answer, no failure
    assert chart.problems == []


def test_what_is_this_without_a_depth_camera_is_reported(image_folder):
    robot = make_robot(image_folder)
    chart = EvaChart(robot)
    say(chart, "what is this")
    assert wait_until(lambda: chart.state_id == "main")
    assert any("depth camera" in p for p in chart.problems)
    assert "depth camera" in robot.speaker.transcript[-1]


def enrolled_anna(image_folder, tmp_path):
    from facedb.store import StoredFace

    robot = make_robot_with_people(image_folder, tmp_path)
    crops = [StoredFace(np.full((100, 100), i, np.uint8), source="test") for i in range(3)]
    robot.people.db.add("Anna", crops)
    return robot


def test_learning_a_known_person_asks_first_and_no_adds_nothing(image_folder, tmp_path):
    robot = enrolled_anna(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "learn person anna")
    assert chart.state_id == "confirm"
    assert "Shall I learn more of Anna's face?" in robot.speaker.transcript[-1]
    # while the question is open only answers (and stop, goodbye, again) may be said
    allowed = chart.listening_for(chart_language().intents)
    assert {"yes", "no", "stop"} <= allowed and "follow" not in allowed
    say(chart, "follow me")  # not an answer: asked again, still waiting
    assert chart.state_id == "confirm"
    assert robot.speaker.transcript[-1] == "Please say yes or no."
    say(chart, "no")
    assert chart.state_id == "main"
    assert robot.speaker.transcript[-1] == "OK, I learn nothing more of Anna."
    assert robot.people.db.people()[0].images == 3


def test_yes_learns_more_of_the_known_person(image_folder, tmp_path):
    robot = enrolled_anna(image_folder, tmp_path)
    chart = EvaChart(robot)
    say(chart, "learn person ANNA")
    say(chart, "yes")
    assert chart.state_id == "learn_person"
    assert chart.slots == {"person": "Anna"}
    assert robot.speaker.transcript[-1] == "Please look at me, Anna."
    say(chart, "stop")  # preempted: still only the three first crops
    assert chart.state_id == "main"
    assert robot.people.db.people()[0].images == 3


def test_yes_without_a_question_is_not_understood(image_folder):
    robot = make_robot(image_folder)
    chart = EvaChart(robot)
    assert "yes" not in chart.listening_for(chart_language().intents)
    say(chart, "yes")
    assert robot.speaker.transcript[-1] == NOT_UNDERSTOOD
    assert chart.state_id == "main"


def test_replies_follow_the_robot_language(image_folder, tmp_path):
    robot = make_robot_with_people(image_folder, tmp_path)
    robot.language = "de"
    chart = EvaChart(robot)
    chart.send("command", intent=command_language("de").parse("wer bin ich"), text="wer bin ich")
    assert feed_frames(robot, lambda: chart.state_id == "main")
    assert robot.speaker.transcript == ["Lass mich dich ansehen.", "Ich sehe kein Gesicht."]


def test_words_that_are_no_command_do_not_stop_the_activity(image_folder):
    robot = make_robot(image_folder)
    chart = EvaChart(robot)
    say(chart, "follow me")
    say(chart, "what a lovely day")  # heard, but no command
    assert chart.state_id == "follow_face"
    assert robot.speaker.transcript[-1] == NOT_UNDERSTOOD
    say(chart, "stop")
    assert chart.state_id == "main" and robot.speaker.transcript[-1] == "OK, I stopped."
