"""The ROS 2 messages Eva sends and takes, as Cyclone DDS types with ROS 2's DDS names.

ROS 2 maps `pkg/msg/Type` to the DDS type `pkg::msg::dds_::Type_` with the fields in
the order of the .msg file; a plain DDS participant that uses the same name and layout
is understood by every ROS 2 node. The layouts are those of Humble (and later: these
messages have not changed since). tests/test_ros_messages.py checks every type's CDR
bytes against rosbags' own serialiser of the ROS 2 definition.

`uint8[]` is `sequence[uint8]`, as ROS 2's IDL has it (cyclonedds' faster `bytes` is
an octet sequence it cannot describe to XTypes peers); a 36 KB JPEG takes 0.7-5 ms to
serialise, so the camera topic is rate-limited (`ros.camera_hz`).

Importing this module imports cyclonedds; `app.ros.require_dds` says what to install.
"""

import math
from dataclasses import dataclass

import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header
    format: str
    data: t.sequence[t.uint8]


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: t.byte
    name: str
    message: str
    hardware_id: str
    values: t.sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: t.sequence[DiagnosticStatus]


# The ROS 2 name of each type (for rosbag2 connections and the tests).
ROS_TYPES: dict[type, str] = {
    String: "std_msgs/msg/String",
    JointState: "sensor_msgs/msg/JointState",
    CompressedImage: "sensor_msgs/msg/CompressedImage",
    DiagnosticArray: "diagnostic_msgs/msg/DiagnosticArray",
}


def stamp(seconds: float) -> Time:
    """builtin_interfaces/Time of a time in seconds (since the epoch, as ROS stamps are)."""
    whole = math.floor(seconds)
    nanoseconds = round((seconds - whole) * 1e9)  # of the fraction: 1e9 x epoch seconds is inexact
    if nanoseconds == 1_000_000_000:
        whole, nanoseconds = whole + 1, 0
    return Time(sec=whole, nanosec=nanoseconds)


def header(seconds: float, frame_id: str = "") -> Header:
    return Header(stamp(seconds), frame_id)


def joint_state(
    seconds: float, names: list[str], degrees: list[float], dps: list[float]
) -> JointState:
    """Joint angles and speeds, given in degrees as Eva keeps them, in ROS's radians."""
    return JointState(
        header(seconds),
        list(names),
        [math.radians(d) for d in degrees],
        [math.radians(d) for d in dps],
        [],
    )


def jpeg_image(seconds: float, frame_id: str, jpeg: bytes) -> CompressedImage:
    return CompressedImage(header(seconds, frame_id), "jpeg", bytes(jpeg))


def diagnostics(seconds: float, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    return DiagnosticArray(header(seconds), statuses)


def status(level: int, name: str, message: str, values: dict[str, str]) -> DiagnosticStatus:
    pairs = [KeyValue(str(k), str(v)) for k, v in values.items()]
    return DiagnosticStatus(level, name, message, "eva", pairs)
