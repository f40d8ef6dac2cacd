"""A Kinect's depth noise, shared by the simulated depth camera (which adds it) and the
people detector (which allows for it)."""

from __future__ import annotations

import numpy as np


def depth_sigma(z: np.ndarray) -> np.ndarray:
    """A Kinect's axial depth noise at depth z (Nguyen et al. 2012): 1.2 mm + 1.9 mm
    (z - 0.4 m)^2, 4 cm at 5 m. Floor and walls far away are that rough. Keeps z's
    float type (the simulated camera works in float32)."""
    return 0.0012 + 0.0019 * np.square(z - 0.4)
