"""The depth-camera protocol and its message: an organised grid of 3D points.

Kept apart from hardware/protocols.py so the colour-camera protocols stay as they
are; states/ sees depth sensors only through this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One capture: H x W x 3 float32 points in metres (camera frame: x right, y down,
    z forward; NaN where the sensor measured nothing), optional H x W x 3 RGB colours,
    and the capture time in seconds."""

    t: float
    points: np.ndarray
    colors: np.ndarray | None = None
    index: int = 0

    @property
    def width(self) -> int:
        return int(self.points.shape[1])

    @property
    def height(self) -> int:
        return int(self.points.shape[0])


@runtime_checkable
class DepthCamera(Protocol):
    """A depth sensor. `read` returns the newest capture or raises DeviceError."""

    name: str

    def open(self) -> None: ...

    def read(self) -> DepthFrame: ...

    def close(self) -> None: ...
