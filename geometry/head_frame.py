"""The head's world frame and the camera frame of a pan/tilt pose.

World frame: origin at the pan/tilt centre, x forward (pan 0), y to the head's left,
z up. Camera frame: x right, y down, z forward (the depth sensor's and OpenCV's). Both
cameras sit at the pan/tilt centre (their offset of a few centimetres is left out), so a
pose is a rotation only.
"""

from __future__ import annotations

import math

import numpy as np


def head_rotation(pan_deg: float, tilt_deg: float) -> np.ndarray:
    """World-to-camera rotation (rows: right, down, forward) for a head pose: a camera-frame
    point p is `R.T @ p` in the world frame."""
    p, t = math.radians(pan_deg), math.radians(tilt_deg)
    forward = np.array([math.cos(t) * math.cos(p), math.cos(t) * math.sin(p), math.sin(t)])
    right = np.array([math.sin(p), -math.cos(p), 0.0])
    return np.stack([right, np.cross(forward, right), forward])
