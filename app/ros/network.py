"""Where Eva's ROS 2 traffic goes: the DDS domain, the loopback-only default, topic names.

By default DDS stays on the loopback interface (no multicast, the one peer 127.0.0.1),
so nothing leaves the machine until a user asks for it: a CYCLONEDDS_URI of their own
(another interface, multicast, peers) is honoured as it is. ROS 2 peers on the same
machine must then use the same settings (README, "With ROS 2").

ROS 2's topic `/eva/state` is the DDS topic `rt/eva/state`; a namespace keeps two Evas
on one domain apart.
"""

from __future__ import annotations

import os
import re

LOOPBACK_CONFIG = (
    "<CycloneDDS><Domain id='any'>"
    "<General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
    "</Domain></CycloneDDS>"
)
# ROS 2's usable domain ids (the DDS port arithmetic leaves no more on Linux)
MAX_DOMAIN_ID = 232
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def use_loopback_unless_configured(environ=os.environ) -> bool:
    """Set CYCLONEDDS_URI to the loopback configuration unless the user set their own;
    True when Eva's default is in force. Must run before the first participant exists."""
    if environ.get("CYCLONEDDS_URI"):
        return False
    environ["CYCLONEDDS_URI"] = LOOPBACK_CONFIG
    return True


def domain_id(configured: int, environ=os.environ) -> int:
    """`ros.domain_id` when set (>= 0), else $ROS_DOMAIN_ID as ROS 2 reads it, else 0."""
    if configured >= 0:
        return configured
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    if not text.isdigit() or int(text) > MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID = {text!r}: must be a whole number 0..{MAX_DOMAIN_ID}")
    return int(text)


def check_namespace(namespace: str) -> str:
    """The namespace in ROS 2's form ('/eva', '/lab/eva2'); ValueError naming what is wrong."""
    parts = namespace.strip("/").split("/") if namespace.strip("/") else []
    for part in parts:
        if not _NAME.fullmatch(part):
            raise ValueError(
                f"ros.namespace = {namespace!r}: each part must start with a letter and hold "
                "only letters, digits and '_' (e.g. '/eva' or '/lab/eva2')"
            )
    return "/" + "/".join(parts)


def ros_topic(namespace: str, name: str) -> str:
    """A topic's ROS 2 name: `name` under the namespace unless it is absolute."""
    if name.startswith("/"):
        return name
    namespace = check_namespace(namespace)
    return f"{namespace.rstrip('/')}/{name}"


def dds_topic(ros_name: str) -> str:
    """The DDS topic of a ROS 2 topic: `/eva/state` -> `rt/eva/state`."""
    return "rt" + ros_name


def ros_qos():
    """ROS 2's default QoS profile: reliable, keep last 10, volatile."""
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
    )
