"""The live ROS 2 interface in this process, seen from a second DDS participant on a
private domain over loopback: what it publishes, and the answers to bad commands and head
goals (refused with a reason on <ns>/refused; the interface keeps running)."""

import json
import math
import random
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds is not installed (the [ros] extra)")

from app.ros.network import use_loopback_unless_configured  # noqa: E402

use_loopback_unless_configured()  # before the first participant of this process

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from app.config import RosConfig  # noqa: E402
from app.ros import messages as m  # noqa: E402
from app.ros.network import ros_qos  # noqa: E402
from app.ros.node import RosBoard, RosInterface  # noqa: E402
from hardware.protocols import Frame, HeadPose  # noqa: E402
from hardware.sim.head import SimulatedHead  # noqa: E402


class Head:
    """The robot as the interface needs it: a simulated head, no goal sender (lockstep)."""

    def __init__(self):
        self.head = SimulatedHead()
        self.head.open()
        self.goals = None


@pytest.fixture
def peer():
    """(board, robot, interface, a participant of the test's own) on a domain of its own."""
    domain = random.randint(100, 200)
    board, robot = RosBoard(), Head()
    ros = RosInterface(RosConfig(domain_id=domain, namespace="/test_eva"), board, robot).start()
    participant = DomainParticipant(domain)
    yield board, robot, ros, participant
    ros.stop()


def reader(participant, name, kind):
    qos = ros_qos()
    return DataReader(participant, Topic(participant, name, kind, qos=qos), qos=qos)


def writer(participant, name, kind):
    qos = ros_qos()
    return DataWriter(participant, Topic(participant, name, kind, qos=qos), qos=qos)


def matched(*entities, timeout=10.0):
    """Wait until each of the test's readers and writers has found Eva's side of its topic:
    a sample written before that is lost (volatile), so a fixed sleep failed on a busy
    machine."""
    deadline = time.monotonic() + timeout
    for entity in entities:
        status = (
            entity.get_publication_matched_status
            if isinstance(entity, DataWriter)
            else entity.get_subscription_matched_status
        )
        while status().current_count < 1:
            assert time.monotonic() < deadline, f"{entity} found no peer in {timeout} s"
            time.sleep(0.02)


def wait_for(read, count=1, timeout=5.0):
    got, deadline = [], time.monotonic() + timeout
    while len(got) < count and time.monotonic() < deadline:
        got += read.take(N=100)
        time.sleep(0.02)
    return got


def frames(board, state="main", n=3, pose=None):
    pose = pose or HeadPose(0.0, 0.0)
    for i in range(n):
        board.frame(Frame(i / 30, np.zeros((48, 64, 3), np.uint8), i), state, pose)
        time.sleep(0.04)


def test_joint_states_state_and_camera_reach_another_participant(peer):
    board, _, ros, participant = peer
    joints = reader(participant, "rt/test_eva/joint_states", m.JointState)
    states = reader(participant, "rt/test_eva/state", m.String)
    images = reader(participant, "rt/test_eva/camera/image/compressed", m.CompressedImage)
    matched(joints, states, images)
    frames(board, pose=HeadPose(30.0, -10.0))
    joint = wait_for(joints)[-1]
    assert list(joint.name) == ["pan", "tilt"]
    assert joint.position == pytest.approx([math.radians(30.0), math.radians(-10.0)])
    assert json.loads(wait_for(states)[-1].data)["state"] == "main"
    image = wait_for(images)[0]
    assert image.format == "jpeg" and bytes(image.data[:2]) == b"\xff\xd8"


def test_a_malformed_command_is_refused_with_its_reason_and_a_good_one_is_queued(peer):
    board, _, ros, participant = peer
    refused = reader(participant, "rt/test_eva/refused", m.String)
    commands = writer(participant, "rt/test_eva/command", m.String)
    matched(refused, commands)
    commands.write(m.String("follow\x07 me"))
    commands.write(m.String("   "))
    commands.write(m.String("follow me"))
    answers = [json.loads(s.data) for s in wait_for(refused, 2)]
    assert [a["topic"] for a in answers] == ["/test_eva/command"] * 2
    assert "control character" in answers[0]["reason"]
    assert "empty" in answers[1]["reason"]
    deadline = time.monotonic() + 3
    due = []
    while not due and time.monotonic() < deadline:
        due = [(source, command.text) for source, (_, command) in board.due_with_source(0.0)]
        time.sleep(0.02)
    assert due == [("ros", "follow me")]  # the session's reports say who sent it


@pytest.mark.parametrize(
    ("names", "positions", "state", "reason"),
    [
        (["pan"], [math.nan], "main", "finite"),
        (["pan", "tilt"], [0.1, math.radians(80)], "main", "out of reach"),
        (["neck"], [0.1], "main", "joints are pan, tilt"),
        (["pan", "pan"], [0.1, 0.2], "main", "each once"),
        (["pan", "tilt"], [0.1], "main", "2 names, 1 positions"),
        (["pan"], [0.1], "follow_face", "only in main, and Eva is in follow_face"),
    ],
)
def test_a_bad_head_goal_is_refused_and_the_head_stays(peer, names, positions, state, reason):
    board, robot, ros, participant = peer
    refused = reader(participant, "rt/test_eva/refused", m.String)
    goals = writer(participant, "rt/test_eva/head_goal", m.JointState)
    frames(board, state=state, n=1)
    matched(refused, goals)
    goals.write(m.JointState(m.header(0.0), names, positions, [], []))
    answer = json.loads(wait_for(refused)[0].data)
    assert answer["topic"] == "/test_eva/head_goal"
    assert reason in answer["reason"]
    assert robot.head.goal() == HeadPose(0.0, 0.0)


def test_a_head_goal_in_main_moves_the_head(peer):
    board, robot, ros, participant = peer
    goals = writer(participant, "rt/test_eva/head_goal", m.JointState)
    frames(board, n=1)
    matched(goals)
    goals.write(m.JointState(m.header(0.0), ["tilt"], [math.radians(-12.0)], [], []))
    deadline = time.monotonic() + 3
    while robot.head.goal() == HeadPose(0.0, 0.0) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert robot.head.goal() == HeadPose(0.0, pytest.approx(-12.0))


def test_a_second_eva_in_the_same_namespace_is_told_to_take_another(peer, capsys):
    board, robot, ros, participant = peer
    second = RosInterface(RosConfig(domain_id=ros.domain, namespace="/test_eva"), RosBoard())
    second.start()
    try:
        deadline, said = time.monotonic() + 10, ""
        while "give each Eva its own ros.namespace" not in said and time.monotonic() < deadline:
            time.sleep(0.1)
            said += capsys.readouterr().err
    finally:
        second.stop()
    assert f"another participant publishes /test_eva/state on domain {ros.domain}" in said


def test_evas_in_two_namespaces_do_not_warn(peer, capsys):
    board, robot, ros, participant = peer
    second = RosInterface(RosConfig(domain_id=ros.domain, namespace="/test_eva2"), RosBoard())
    second.start()
    time.sleep(3.0)  # three rounds of the check
    second.stop()
    assert "another participant" not in capsys.readouterr().err


def test_a_peer_writing_the_command_topic_with_another_type_is_named(peer, capsys):
    board, robot, ros, participant = peer
    foreign = writer(participant, "rt/test_eva/command", m.JointState)
    foreign.write(m.JointState(m.header(0.0), ["pan"], [0.1], [], []))
    deadline, said = time.monotonic() + 10, ""
    while "will not see it" not in said and time.monotonic() < deadline:
        time.sleep(0.1)
        said += capsys.readouterr().err
    assert (
        "a peer writes /test_eva/command as sensor_msgs::msg::dds_::JointState_; "
        "Eva uses std_msgs/msg/String there"
    ) in said
    assert list(board.due(0.0)) == []  # nothing of it reached the session


def test_a_bench_run_that_fails_before_the_ros_traffic_leaves_no_listener():
    """`eva bench pipeline --ros` starts a listening process for a day; a run that fails
    first must not leave it behind."""
    from app.ros.load import RosTraffic

    with pytest.raises(RuntimeError, match="the pipeline failed"):
        with RosTraffic(RosConfig(domain_id=random.randint(100, 200))) as traffic:
            listener = traffic.listener
            assert listener.poll() is None
            raise RuntimeError("the pipeline failed")
    assert listener.poll() is not None
