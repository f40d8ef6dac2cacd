"""Devices behind small protocols: real adapters and simulated ones."""

from hardware.protocols import (
    Camera,
    DeviceError,
    Frame,
    HeadPose,
    JointLimits,
    PanTiltHead,
    Speaker,
)

__all__ = ["Camera", "DeviceError", "Frame", "HeadPose", "JointLimits", "PanTiltHead", "Speaker"]
