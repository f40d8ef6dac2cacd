"""A camera on a stand, without servos: the head that cannot turn.

Lets Eva run with only a webcam: it still detects, tracks and answers, and
every goal it would have sent is kept so the user can see what it wanted.
"""

from __future__ import annotations

from hardware.protocols import DeviceError, HeadPose, JointLimits


class FixedHead:
    """Always at (0, 0); remembers the last goal it was asked for."""

    name = "fixed head"

    def __init__(self, limits: JointLimits | None = None):
        self.limits = limits or JointLimits()
        self.last_goal: HeadPose | None = None
        self._open = False

    def open(self) -> None:
        self._open = True

    def move_to(self, goal: HeadPose) -> None:
        if not self._open:
            raise DeviceError(self.name, "move_to before open()")
        self.last_goal = self.limits.clamp(goal)

    def position(self) -> HeadPose:
        return HeadPose(0.0, 0.0)

    def set_torque(self, on: bool) -> None:
        pass

    def close(self) -> None:
        self._open = False
