"""Eva's ROS 2 messages are byte for byte what ROS 2 sends: each type's CDR as cyclonedds
writes it equals rosbags' own serialiser of the ROS 2 (Humble) definition, built
independently from the same values; type and topic names follow ROS 2's DDS mapping."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds is not installed (the [ros] extra)")
pytest.importorskip("rosbags", reason="rosbags is not installed (the [ros] extra)")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from app.ros import messages as m  # noqa: E402
from app.ros.network import check_namespace, dds_topic, domain_id, ros_topic  # noqa: E402
from app.ros.topics import PUBLISHED, SUBSCRIBED, faces_document, to_json, topic_names  # noqa: E402
from app.status import Heard  # noqa: E402
from hardware.protocols import HeadPose  # noqa: E402
from perception.geometry import Box, Detection  # noqa: E402
from perception.tracker import Track  # noqa: E402
from states.follow_face import FollowStep  # noqa: E402

STORE = get_typestore(Stores.ROS2_HUMBLE)


def ros_name(idl_struct_type) -> str:
    """`pkg::msg::dds_::Type_` -> `pkg/msg/Type`: ROS 2's DDS type naming, undone."""
    package, kind, dds, name = idl_struct_type.__idl_typename__.split("::")
    assert dds == "dds_" and name.endswith("_"), idl_struct_type.__idl_typename__
    return f"{package}/{kind}/{name[:-1]}"


def as_rosbags(message):
    """The same message as a rosbags object, field by field by name: a field rosbags'
    definition lacks, or one it has and Eva's lacks, is a TypeError."""
    values = {}
    for name, value in vars(message).items():
        if hasattr(type(value), "__idl_typename__"):
            value = as_rosbags(value)
        elif isinstance(value, bytes):
            value = np.frombuffer(value, dtype=np.uint8)
        elif isinstance(value, list) and value and hasattr(type(value[0]), "__idl_typename__"):
            value = [as_rosbags(v) for v in value]
        elif isinstance(value, list) and all(isinstance(v, float) for v in value):
            value = np.array(value, dtype=np.float64)
        values[name] = value
    return STORE.types[ros_name(type(message))](**values)


def assert_same_bytes(message):
    ours = message.serialize()
    theirs = bytes(STORE.serialize_cdr(as_rosbags(message), ros_name(type(message))))
    assert ours == theirs


def a_step() -> FollowStep:
    box = Box(100.0, 80.0, 160.0, 150.0)
    track = Track(box, (12.5, -3.0), 2.0, 2.0, 5, True, track_id=3)
    other = Track(Box(300, 90, 340, 140), (0.0, 0.0), 2.0, 1.9, 4, False, track_id=4)
    return FollowStep(
        60,
        2.0,
        HeadPose(4.0, -2.0),
        (Detection(box, 7),),
        track,
        None,
        False,
        (track, other),
        names=((3, "Anna"),),
    )


def test_joint_state_bytes_equal_rosbags_and_angles_are_radians():
    message = m.joint_state(1_765_000_000.25, ["pan", "tilt"], [30.0, -10.0], [90.0, 0.0])
    assert_same_bytes(message)
    assert message.position == pytest.approx([math.pi / 6, -math.pi / 18])
    assert message.velocity == pytest.approx([math.pi / 2, 0.0])
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (1_765_000_000, 250_000_000)


def test_compressed_image_bytes_equal_rosbags():
    import cv2

    ok, jpeg = cv2.imencode(".jpg", np.full((48, 64, 3), 127, np.uint8))
    assert ok
    message = m.jpeg_image(12.5, "eva_camera", jpeg.tobytes())
    assert message.format == "jpeg"
    assert_same_bytes(message)


def test_diagnostic_array_bytes_equal_rosbags():
    message = m.diagnostics(
        3.0,
        [
            m.status(m.OK, "eva: camera", "30.0 frames/s", {"fps": "30.00", "frame": 7}),
            m.status(m.WARN, "eva: faults", "command: empty", {"refused": 1}),
            m.status(m.ERROR, "eva: head", "no answer", {}),
        ],
    )
    assert_same_bytes(message)


@pytest.mark.parametrize(
    "document",
    [
        faces_document(a_step()),
        {"state": "follow_face", "t": 2.0},
        {"people": ["Anna", "Zoë"]},
        Heard(1.0, "follow me", intent="follow", reply="").to_json(),
        {"topic": "/eva/command", "input": "\x07", "reason": "command: a control character"},
    ],
    ids=["faces", "state", "people", "heard", "refused"],
)
def test_string_messages_bytes_equal_rosbags(document):
    assert_same_bytes(m.String(to_json(document)))


def test_a_figure_that_is_not_a_number_is_published_as_null_not_refused():
    """json.dumps(allow_nan=False) raised at the first NaN, and the topic went unpublished."""
    text = to_json({"speed": math.nan, "faces": [{"depth": math.inf}]})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in {text}")) == {
        "speed": None,
        "faces": [{"depth": None}],
    }


def test_faces_name_each_track_and_the_followed_one():
    faces = json.loads(to_json(faces_document(a_step())))
    assert [(f["id"], f["followed"], f["detected"], f["name"]) for f in faces["faces"]] == [
        (3, True, True, "Anna"),
        (4, False, False, None),
    ]
    assert faces["faces"][0]["box"] == [100.0, 80.0, 160.0, 150.0]
    assert faces["detections"] == [[100.0, 80.0, 160.0, 150.0]]


def test_every_topic_type_is_a_ros2_type_eva_has():
    types = {ros: cls for cls, ros in m.ROS_TYPES.items()}
    for spec in {**PUBLISHED, **SUBSCRIBED}.values():
        assert spec.ros_type in STORE.types
        assert ros_name(types[spec.ros_type]) == spec.ros_type


def test_topic_names_follow_ros2_dds_mapping_under_the_namespace():
    names = topic_names("/eva")
    assert dds_topic(names["joint_states"]) == "rt/eva/joint_states"
    assert dds_topic(names["command"]) == "rt/eva/command"
    assert dds_topic(names["head_goal"]) == "rt/eva/head_goal"
    assert dds_topic(names["camera"]) == "rt/eva/camera/image/compressed"
    assert dds_topic(names["diagnostics"]) == "rt/diagnostics"  # one for the whole robot
    assert topic_names("/lab/eva2/")["state"] == "/lab/eva2/state"
    assert ros_topic("", "state") == "/state"


@pytest.mark.parametrize("bad", ["/2eva", "/eva-2", "/eva//x y", "/é"])
def test_a_bad_namespace_is_refused_naming_the_key(bad):
    with pytest.raises(ValueError, match=r"ros\.namespace"):
        check_namespace(bad)


def test_domain_from_the_config_else_ros_domain_id_else_0():
    assert domain_id(7, {"ROS_DOMAIN_ID": "42"}) == 7
    assert domain_id(-1, {"ROS_DOMAIN_ID": "42"}) == 42
    assert domain_id(-1, {}) == 0
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        domain_id(-1, {"ROS_DOMAIN_ID": "lab"})
