"""Eva as a ROS 2 peer over Cyclone DDS, and sessions as rosbag2 files (optional extra).

Nothing here needs ROS: a DDS participant with ROS 2's topic and type names is a ROS 2
peer. cyclonedds and rosbags come with `pip install 'eva-robot-head[ros]'`; Eva runs
without them, and only `eva run --ros` and `eva export bag` ask for them
(`require_dds`, `require_rosbags`).

- `app/ros/network.py`: the domain, the loopback-only default, topic names
- `app/ros/topics.py`: the topics, their types and their JSON documents
- `app/ros/messages.py`: the ROS 2 message types as cyclonedds IdlStructs
- `app/ros/node.py`: `RosBoard` and `RosInterface`, the live interface
- `app/ros/bag.py`: `export_bag`, a `--record` folder as a rosbag2 (MCAP)
"""

from __future__ import annotations

EXTRA = "pip install 'eva-robot-head[ros]'"


class RosError(OSError):
    """The ROS 2 interface cannot run (cyclonedds missing, a bad namespace); says why."""


def require_dds() -> None:
    """Import cyclonedds, or say which extra to install."""
    try:
        import cyclonedds.domain  # noqa: F401
    except ImportError as err:
        raise RosError(f"ROS 2 interface: cyclonedds is not installed ({EXTRA})") from err


def require_rosbags() -> None:
    try:
        import rosbags.rosbag2  # noqa: F401
    except ImportError as err:
        raise RosError(f"rosbag2 export: rosbags is not installed ({EXTRA})") from err
