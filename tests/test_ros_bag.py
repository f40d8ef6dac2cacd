"""`eva export bag` writes a recorded session as a rosbag2 (MCAP) that rosbags reads back:
the topics, one joint state and one image per recorded frame, the state on each change,
every command with its intent, on the recording's clock; bad input is refused, named."""

import json
import math
import os

import pytest
from eva_cli import run_eva

pytest.importorskip("cyclonedds", reason="cyclonedds is not installed (the [ros] extra)")
pytest.importorskip("rosbags", reason="rosbags is not installed (the [ros] extra)")

from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from app.recording import read_recording  # noqa: E402

COMMANDS = "0.3 hello\n0.8 follow me\n2.5 stop\n3 goodbye\n"
STORE = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("bag")
    (out / "c.txt").write_text(COMMANDS)
    # No depth camera: no object model to prepare, the session starts at once.
    (out / "eva.toml").write_text('[speaker]\nkind = "transcript"\n[objects]\ndepth = "none"\n')
    config = ("--config", out / "eva.toml")
    result = run_eva("run", "--sim", *config, "--commands", out / "c.txt", "--record", out / "rec")
    assert result.returncode == 0, result.stderr
    result = run_eva("export", "bag", out / "rec", out / "bag")
    assert result.returncode == 0, result.stderr
    assert "/eva/joint_states:" in result.stdout
    return out


def messages(folder):
    """{topic: [(log time ns, message)]} of a bag, read and deserialised by rosbags."""
    assert "storage_identifier: mcap" in (folder / "metadata.yaml").read_text()
    read = {}
    with Reader(folder) as reader:
        for connection, t, raw in reader.messages():
            message = STORE.deserialize_cdr(raw, connection.msgtype)
            read.setdefault(connection.topic, []).append((t, message))
        types = {c.topic: c.msgtype for c in reader.connections}
    return read, types


def test_the_bag_has_a_joint_state_and_an_image_per_frame_on_the_recordings_clock(bag):
    recording = read_recording(bag / "rec")
    read, types = messages(bag / "bag")
    assert types == {
        "/eva/joint_states": "sensor_msgs/msg/JointState",
        "/eva/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
        "/eva/state": "std_msgs/msg/String",
        "/eva/heard": "std_msgs/msg/String",
    }
    joints, images = read["/eva/joint_states"], read["/eva/camera/image/compressed"]
    assert len(joints) == len(images) == len(recording.frames) > 60
    start_ns = joints[0][0] - round(recording.frames[0].t * 1e9)
    for (t, joint), frame in zip(joints, recording.frames, strict=True):
        assert t - start_ns == pytest.approx(frame.t * 1e9, abs=1e3)  # within a microsecond
        stamp = joint.header.stamp.sec * 10**9 + joint.header.stamp.nanosec
        assert stamp == pytest.approx(t, abs=1e3)
        assert list(joint.name) == ["pan", "tilt"]
        assert joint.position == pytest.approx(
            [math.radians(frame.pose.pan), math.radians(frame.pose.tilt)]
        )
    first = recording.frames[0]
    jpeg = (bag / "rec" / "frames" / f"{first.index:06d}.jpg").read_bytes()
    assert images[0][1].format == "jpeg"
    assert bytes(images[0][1].data) == jpeg  # the frame as recorded, not encoded again


def test_the_state_on_each_change_and_every_command_with_its_intent(bag):
    recording = read_recording(bag / "rec")
    read, _ = messages(bag / "bag")
    changes = [
        f.state
        for i, f in enumerate(recording.frames)
        if i == 0 or f.state != recording.frames[i - 1].state
    ]
    states = [json.loads(m.data)["state"] for _, m in read["/eva/state"]]
    assert states == changes
    assert "follow_face" in states
    heard = [json.loads(m.data) for _, m in read["/eva/heard"]]
    assert [h["text"] for h in heard] == [c.text for c in recording.commands]
    assert [h["intent"]["name"] for h in heard] == ["hello", "follow", "stop", "goodbye"]


def test_an_existing_out_folder_is_refused_and_kept(bag, tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    result = run_eva("export", "bag", bag / "rec", out)
    assert result.returncode == 2
    assert f"{out} exists already" in result.stderr
    assert os.listdir(out) == ["mine.txt"]


def test_a_folder_that_is_no_recording_is_named(tmp_path):
    result = run_eva("export", "bag", tmp_path, tmp_path / "bag")
    assert result.returncode == 2
    assert f"{tmp_path} is no recording: session.json is missing" in result.stderr
    assert not (tmp_path / "bag").exists()
    assert not (tmp_path / ".bag.partial").exists()


def test_a_frame_that_does_not_decode_is_named_and_no_bag_is_left(bag, tmp_path):
    """It was copied into the bag as it was, and the export said it wrote the bag."""
    import shutil

    rec = tmp_path / "rec"
    shutil.copytree(bag / "rec", rec)
    (rec / "frames" / "000010.jpg").write_bytes(b"hello")
    result = run_eva("export", "bag", rec, tmp_path / "out")
    assert result.returncode == 2, result.stderr
    assert "000010.jpg" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / ".out.partial").exists()
