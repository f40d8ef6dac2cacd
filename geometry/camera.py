"""The pinhole camera model every layer shares: image size, focal lengths, principal point.

One class serves the Kinect-style depth camera (fixed intrinsics, principal point at
319.5, 239.5) and the colour camera on the head (focal lengths from its field of
view, principal point at width/2, height/2), so the head controller, the simulated
world and the depth renderers cannot drift apart.

Angles are degrees left of and above the optical axis (pan and tilt turn the same
way); pixels count right and down from the top-left. The two cameras read pixel
coordinates differently, which is why their principal points differ by half a
pixel: the depth camera's pixel (u, v) is the point u, v (pixel centres at whole
numbers), the colour camera's pixel u spans [u, u + 1) (centres at u + 0.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pinhole:
    """A pinhole camera in pixels; the defaults are a Kinect's 640x480 depth camera."""

    width: int = 640
    height: int = 480
    fx: float = 525.0
    fy: float = 525.0
    cx: float = 319.5
    cy: float = 239.5

    @classmethod
    def from_fov(cls, width: int, height: int, fov_deg: tuple[float, float]) -> Pinhole:
        """The camera whose image of width x height spans fov_deg (horizontal, vertical)."""
        return cls(
            width,
            height,
            fx=(width / 2) / math.tan(math.radians(fov_deg[0] / 2)),
            fy=(height / 2) / math.tan(math.radians(fov_deg[1] / 2)),
            cx=width / 2,
            cy=height / 2,
        )

    def u_of(self, left_deg: float) -> float:
        """Image column of a direction left_deg left of the optical axis."""
        return self.cx - self.fx * _tan_deg(left_deg)

    def v_of(self, up_deg: float) -> float:
        """Image row of a direction up_deg above the optical axis."""
        return self.cy - self.fy * _tan_deg(up_deg)

    def pixel_of(self, left_deg: float, up_deg: float) -> tuple[float, float]:
        """Pixel at which a direction left_deg left of and up_deg above the axis appears."""
        return self.u_of(left_deg), self.v_of(up_deg)

    def angles_of(self, u: float, v: float) -> tuple[float, float]:
        """Degrees left of and above the optical axis at which pixel (u, v) lies."""
        return (
            math.degrees(math.atan((self.cx - u) / self.fx)),
            math.degrees(math.atan((self.cy - v) / self.fy)),
        )

    def shift_for_turn(
        self, u: float, v: float, d_pan: float, d_tilt: float
    ) -> tuple[float, float]:
        """How far pixel (u, v) moves in the image when the head turns by (d_pan, d_tilt)."""
        left, up = self.angles_of(u, v)
        nu, nv = self.pixel_of(left - d_pan, up - d_tilt)
        return nu - u, nv - v

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates (u, v) of camera-frame points (N x 3: x right, y down, z forward)."""
        z = points[:, 2]
        return self.fx * points[:, 0] / z + self.cx, self.fy * points[:, 1] / z + self.cy

    def rays(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inverse of `project` at depth 1: camera-frame x and y of the ray through (u, v)."""
        return (u - self.cx) / self.fx, (v - self.cy) / self.fy


def _tan_deg(angle: float) -> float:
    # Directions at or beyond 90 degrees are behind the image plane: infinitely far out.
    if abs(angle) >= 90.0:
        return math.copysign(math.inf, angle)
    return math.tan(math.radians(angle))
