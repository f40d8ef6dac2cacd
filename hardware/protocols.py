"""The small device protocols the state machine sees, and the messages they exchange.

Every adapter, real or simulated, implements one of these. Of hardware/, states/
imports only the protocols (this module and depth_protocol) and the frame feed that
hands frames to activities, so a new device never changes the behaviour code.
Angles are degrees; pan is positive to the head's left (counter-clockwise seen
from above), tilt positive up; image pixels have their origin top-left.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


class DeviceError(RuntimeError):
    """A device could not be opened or stopped answering; names the device and the cause."""

    def __init__(self, device: str, cause: str, fix: str = ""):
        self.device = device
        self.cause = cause
        self.fix = fix
        message = f"{device}: {cause}"
        if fix:
            message += f" ({fix})"
        super().__init__(message)


@dataclass(frozen=True)
class Frame:
    """One camera image (BGR uint8, HxWx3) and the time it was captured, in seconds."""

    t: float
    image: np.ndarray
    index: int = 0


@dataclass(frozen=True)
class HeadPose:
    """Pan and tilt of the head, in degrees."""

    pan: float
    tilt: float


@dataclass(frozen=True)
class JointLimits:
    """Reach of the head: the controller never asks for a pose outside it."""

    pan_min: float = -90.0
    pan_max: float = 90.0
    tilt_min: float = -30.0
    tilt_max: float = 30.0

    def clamp(self, pose: HeadPose) -> HeadPose:
        return HeadPose(
            pan=min(max(pose.pan, self.pan_min), self.pan_max),
            tilt=min(max(pose.tilt, self.tilt_min), self.tilt_max),
        )

    def contains(self, pose: HeadPose) -> bool:
        return (
            self.pan_min <= pose.pan <= self.pan_max and self.tilt_min <= pose.tilt <= self.tilt_max
        )


@runtime_checkable
class Camera(Protocol):
    """A colour camera. `read` returns the newest frame or raises DeviceError."""

    name: str
    width: int
    height: int
    fov_deg: tuple[float, float]  # horizontal, vertical field of view

    def open(self) -> None: ...

    def read(self) -> Frame: ...

    def close(self) -> None: ...


@runtime_checkable
class PanTiltHead(Protocol):
    """Two joints. `move_to` replaces any goal not yet reached; it never blocks."""

    name: str
    limits: JointLimits

    def open(self) -> None: ...

    def move_to(self, goal: HeadPose) -> None: ...

    def position(self) -> HeadPose: ...

    def set_torque(self, on: bool) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class Speaker(Protocol):
    """Says a sentence. `say` queues the text and returns at once."""

    name: str

    def open(self) -> None: ...

    def say(self, text: str) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class Clock(Protocol):
    """Session time: the wall clock on real devices, the simulation's own in the world."""

    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...
