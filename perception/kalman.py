"""The thesis's Kalman filter on a face box: two corners and their velocities (thesis 4.3).

Names follow the thesis so the lines can be checked against it: state `x`,
covariance `P`, transition `Phi`, measurement matrix `C`, noises `Q` and `R`.
"""

from __future__ import annotations

import numpy as np

from perception.geometry import Box

# Thesis 4.3: Q = 0.01 I; R = 6.5 px standard deviation squared on each corner coordinate.
THESIS_Q = 0.01
THESIS_R = 6.5**2


class BoxKalman:
    """Constant-velocity Kalman filter, x = [x1, y1, x2, y2, vx1, vy1, vx2, vy2] (px, px/s)."""

    def __init__(
        self,
        q: float | tuple[float, float] = THESIS_Q,
        r: float = THESIS_R,
        initial_velocity_var: float = 100.0**2,
    ):
        """`q` is the process noise per step: one value for all of x (the thesis's Q = q I),
        or (position, velocity) variances, in px^2 and (px/s)^2."""
        self.q = q
        self.r = r
        self.initial_velocity_var = initial_velocity_var
        self.C = np.hstack([np.eye(4), np.zeros((4, 4))])  # y = C x
        q_pos, q_vel = (q, q) if np.isscalar(q) else q
        self.Q = np.diag([q_pos] * 4 + [q_vel] * 4)
        self.R = r * np.eye(4)
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None

    @staticmethod
    def Phi(dt: float) -> np.ndarray:
        """Transition over dt seconds: corners move with their velocities."""
        phi = np.eye(8)
        phi[:4, 4:] = dt * np.eye(4)  # Phi = [[I, dt I], [0, I]]
        return phi

    @property
    def initialized(self) -> bool:
        return self.x is not None

    def initialize(self, box: Box) -> None:
        """Start at a measured box with unknown (zero-mean, wide) velocity."""
        self.x = np.array([box.x1, box.y1, box.x2, box.y2, 0.0, 0.0, 0.0, 0.0])
        self.P = np.diag([self.r] * 4 + [self.initial_velocity_var] * 4)

    def predict(self, dt: float) -> Box:
        """Advance the state by dt seconds (every frame, with or without a detection)."""
        self._require()
        if dt < 0:
            raise ValueError(f"Kalman predict needs dt >= 0, got {dt}")
        phi = self.Phi(dt)
        self.x = phi @ self.x  # x = Phi x
        self.P = phi @ self.P @ phi.T + self.Q  # P = Phi P Phi' + Q
        return self.box

    def innovation(self, box: Box, r_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """The innovation y of a measured box and its covariance S (R scaled by r_scale)."""
        self._require()
        z = np.array([box.x1, box.y1, box.x2, box.y2])
        y = z - self.C @ self.x  # innovation y = z - C x
        S = self.C @ self.P @ self.C.T + r_scale * self.R  # S = C P C' + R
        return y, S

    def mahalanobis2(self, box: Box) -> float:
        """Squared Mahalanobis distance of a measured box from the prediction, y' S^-1 y.

        For a box the filter explains it follows a chi-square law with 4 degrees of
        freedom, so a chi-square quantile is a gate in the same units for any box size.
        """
        y, S = self.innovation(box)
        return float(y @ np.linalg.solve(S, y))

    def correct(self, box: Box, r_scale: float = 1.0) -> Box:
        """Fold in a measured box; r_scale > 1 for measurements less exact than a detection."""
        y, S = self.innovation(box, r_scale)
        K = self.P @ self.C.T @ np.linalg.inv(S)  # K = P C' S^-1
        self.x = self.x + K @ y  # x = x + K y
        self.P = (np.eye(8) - K @ self.C) @ self.P  # P = (I - K C) P
        return self.box

    def shift(self, dx: float, dy: float) -> None:
        """Move the box by a known image motion, e.g. the head's own turn between frames."""
        self._require()
        self.x[[0, 2]] += dx
        self.x[[1, 3]] += dy

    @property
    def box(self) -> Box:
        self._require()
        return Box(*(float(v) for v in self.x[:4]))

    @property
    def velocity(self) -> tuple[float, float]:
        """Velocity of the box centre, px/s."""
        self._require()
        vx1, vy1, vx2, vy2 = self.x[4:]
        return (float(vx1 + vx2) / 2.0, float(vy1 + vy2) / 2.0)

    def _require(self) -> None:
        if self.x is None:
            raise RuntimeError("BoxKalman used before initialize()")
