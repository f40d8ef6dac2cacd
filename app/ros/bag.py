"""A `--record` folder as a rosbag2 (MCAP), for ros2 bag, Foxglove and the lab's tools.

The bag has the live interface's topics that a recording holds: joint states and the
camera image of every frame, the state on each change, and every command with its
intent. A recording keeps no detector output (`eva replay` recomputes it), so there is
no faces topic. Messages are serialised by the same cyclonedds types as live
(tests/test_ros_messages.py checks them against rosbags), their definitions are
rosbags' ROS 2 Humble ones.

Time: a recording counts seconds from its start; the bag's clock starts at the
modification time of its session.json, written when the session started.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from app.config import Config, apply
from app.devices import session_language
from app.recording import read_recording
from app.ros import RosError, require_dds, require_rosbags
from app.ros.topics import CAMERA_FRAME, JOINTS, PUBLISHED, state_document, to_json, topic_names
from app.status import Heard


def export_bag(session: str | Path, out: str | Path, namespace: str = "/eva") -> dict[str, int]:
    """Write the recording `session` as the rosbag2 folder `out`; {topic: messages}.

    `out` must not exist; the bag is written beside it and renamed into place when
    complete, so a failure leaves no half bag."""
    require_dds()
    require_rosbags()
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from app.ros import messages as m

    session, out = Path(session), Path(out)
    if out.exists():
        raise RosError(f"{out} exists already; choose a new folder for the bag")
    recording = read_recording(session)  # RecordingError says what is wrong with it
    config = apply(Config(), recording.header["config"], f"{session}/session.json")
    language = session_language(config)
    start = (session / "session.json").stat().st_mtime
    names = topic_names(namespace)
    store = get_typestore(Stores.ROS2_HUMBLE)
    # Written in a folder of its own beside `out` (the .mcap file is named after the bag)
    # and moved into place when complete.
    partial = out.parent / f".{out.name}.partial"
    shutil.rmtree(partial, ignore_errors=True)  # left by an export that failed: never whole
    partial.mkdir(parents=True)
    writer = Writer(partial / out.name, version=9, storage_plugin=StoragePlugin.MCAP)
    counts: dict[str, int] = {}
    try:
        writer.open()
        keys = ("joint_states", "camera", "state", "heard")
        connections = {
            key: writer.add_connection(names[key], PUBLISHED[key].ros_type, typestore=store)
            for key in keys
        }

        def write(key: str, t: float, message) -> None:
            writer.write(connections[key], int(round((start + t) * 1e9)), message.serialize())
            counts[names[key]] = counts.get(names[key], 0) + 1

        last, state = None, None
        for commands, frame in recording.frames_with_commands():
            for command in commands:
                intent = language.parse(command.text)
                heard = Heard(
                    command.t,
                    command.text,
                    intent=intent.name if intent else None,
                    slots=dict(intent.slots) if intent else {},
                    source="script",
                )
                write("heard", command.t, m.String(to_json(heard.to_json())))
            if frame is None:
                continue
            pose, speed = frame.pose, [0.0, 0.0]
            if last is not None and frame.t > last.t:
                dt = frame.t - last.t
                speed = [(pose.pan - last.pose.pan) / dt, (pose.tilt - last.pose.tilt) / dt]
            last = frame
            stamp = start + frame.t
            joints = m.joint_state(stamp, list(JOINTS), [pose.pan, pose.tilt], speed)
            write("joint_states", frame.t, joints)
            recording.image(frame.index)  # one that does not decode is named, not copied
            jpeg = (recording.folder / "frames" / f"{frame.index:06d}.jpg").read_bytes()
            write("camera", frame.t, m.jpeg_image(stamp, CAMERA_FRAME, jpeg))
            if frame.state != state:
                state = frame.state
                write("state", frame.t, m.String(to_json(state_document(state, frame.t))))
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(partial, ignore_errors=True)
        raise
    (partial / out.name).rename(out)
    partial.rmdir()
    return counts
