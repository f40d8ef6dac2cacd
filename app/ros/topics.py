"""Eva's ROS 2 topics: their names under the namespace, their types, and what the JSON
strings among them hold. Shared by the live interface and the rosbag2 export, so a bag
has the same topics a live peer sees.

std_msgs/String carries JSON where ROS 2 has no standard message (faces with Eva's track
ids, the state chart's state, a heard command with its intent): ROS 2's standard
vision_msgs is not part of a base install, and one JSON string is read by
`ros2 topic echo`, Foxglove and a three-line Python node alike.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.json_out import strict_json
from app.ros.network import ros_topic


@dataclass(frozen=True)
class TopicSpec:
    name: str  # relative to the namespace unless it starts with "/"
    ros_type: str
    what: str


PUBLISHED = {
    "joint_states": TopicSpec(
        "joint_states", "sensor_msgs/msg/JointState", "pan, tilt: position (rad), velocity (rad/s)"
    ),
    "camera": TopicSpec(
        "camera/image/compressed",
        "sensor_msgs/msg/CompressedImage",
        "the camera view as JPEG, annotated or raw (ros.camera), at most ros.camera_hz",
    ),
    "faces": TopicSpec("faces", "std_msgs/msg/String", "JSON: the faces tracked on a frame"),
    "people": TopicSpec("people", "std_msgs/msg/String", "JSON: the enrolled people"),
    "state": TopicSpec("state", "std_msgs/msg/String", "JSON: the state chart's state"),
    "heard": TopicSpec(
        "heard", "std_msgs/msg/String", "JSON: each command heard, its intent and Eva's answer"
    ),
    "refused": TopicSpec(
        "refused", "std_msgs/msg/String", "JSON: a command or head goal refused, and why"
    ),
    "diagnostics": TopicSpec(
        "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "camera, head, speech, faults"
    ),
}
SUBSCRIBED = {
    "command": TopicSpec("command", "std_msgs/msg/String", "a command, as if spoken"),
    "head_goal": TopicSpec(
        "head_goal", "sensor_msgs/msg/JointState", "pan/tilt goal (rad), honoured in main only"
    ),
}
JOINTS = ("pan", "tilt")
CAMERA_FRAME = "eva_camera"  # header.frame_id of the camera images


def topic_names(namespace: str) -> dict[str, str]:
    """{key: ROS 2 topic name} of every topic, published and subscribed."""
    specs = {**PUBLISHED, **SUBSCRIBED}
    return {key: ros_topic(namespace, spec.name) for key, spec in specs.items()}


def to_json(document: dict) -> str:
    """A topic's JSON text: compact, a NaN as null (no JSON reader takes NaN)."""
    return strict_json(document, separators=(",", ":"))


def faces_document(step) -> dict:
    """The faces of one follow step (states.follow_face.FollowStep): every track with its
    box in pixels and whether Eva follows it, and the detector's boxes."""
    followed = step.track.track_id if step.track is not None else None
    names = dict(step.names)
    return {
        "frame": step.frame_index,
        "t": round(step.t, 3),
        "faces": [
            {
                "id": track.track_id,
                "box": _box(track.box),
                "velocity": [round(v, 1) for v in track.velocity],
                "detected": track.detected,
                "followed": track.track_id == followed,
                "name": names.get(track.track_id),  # None: not recognised (yet)
            }
            for track in step.tracks
        ],
        "detections": [_box(d.box) for d in step.detections],
        "scanning": step.scanning,
    }


def _box(box) -> list[float]:
    return [round(box.x1, 1), round(box.y1, 1), round(box.x2, 1), round(box.y2, 1)]


def state_document(state: str, t: float) -> dict:
    return {"state": state, "t": round(t, 3)}
