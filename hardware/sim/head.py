"""A simulated pan/tilt head: two joints with an AX-12A's speed, acceleration and read-back.

Each joint follows the time-optimal motion to its goal under a speed and an
acceleration limit (accelerate, cruise, brake), integrated exactly over each
step, so the result does not depend on the step size and never overshoots a
goal that it can still stop for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hardware.protocols import DeviceError, HeadPose, JointLimits

DEVICE = "simulated head"
AX12_STEP_DEG = 300.0 / 1024.0  # an AX-12A reports its angle in 1024 steps over 300 degrees
# Below these a joint counts as at rest on its goal; they only absorb rounding.
_EPS_DEG = 1e-9
_EPS_DPS = 1e-6


@dataclass
class _Joint:
    """Position (deg) and velocity (deg/s) of one joint, and where it is heading."""

    position: float
    velocity: float = 0.0
    goal: float = 0.0

    def advance(self, dt: float, max_speed: float, max_accel: float) -> None:
        """Follow the time-optimal profile toward the goal for dt seconds.

        The profile is piecewise constant acceleration; each loop pass runs one
        phase (reverse, accelerate, cruise or brake) until it ends or time runs
        out, so the position is exact at any dt.
        """
        remaining = dt
        for _ in range(8):  # at most: brake a reverse motion, accelerate, cruise, brake
            if remaining <= 0.0:
                return
            error = self.goal - self.position
            v = self.velocity
            if abs(error) < _EPS_DEG and abs(v) < _EPS_DPS:
                self.position, self.velocity = self.goal, 0.0
                return
            direction = math.copysign(1.0, error) if error != 0.0 else -math.copysign(1.0, v)
            speed = v * direction  # speed toward the goal; negative while moving away
            stopping = speed * speed / (2.0 * max_accel)
            if speed < 0.0:
                accel, duration = direction * max_accel, -speed / max_accel
            elif speed > max_speed:
                accel, duration = -direction * max_accel, (speed - max_speed) / max_accel
            elif stopping >= abs(error) - _EPS_DEG:
                # Braking now lands on the goal, or past it if the goal just moved
                # too close; the next pass then comes back.
                accel, duration = -direction * max_accel, speed / max_accel
            else:
                # Peak speed of an accelerate-then-brake profile covering the error.
                peak = math.sqrt(max_accel * abs(error) + speed * speed / 2.0)
                if peak > max_speed and speed >= max_speed - _EPS_DPS:
                    accel, duration = 0.0, (abs(error) - stopping) / max_speed
                else:
                    accel = direction * max_accel
                    duration = (min(peak, max_speed) - speed) / max_accel
            duration = max(duration, 0.0)
            step = min(duration, remaining)
            self.position += v * step + 0.5 * accel * step * step
            self.velocity = v + accel * step
            remaining -= step


class SimulatedHead:
    """Implements PanTiltHead; `step(dt)` moves the joints, called by the World."""

    name = DEVICE

    def __init__(
        self,
        limits: JointLimits | None = None,
        max_speed_dps: float = 300.0,
        max_accel_dps2: float = 1500.0,
        start: HeadPose | None = None,
    ):
        self.limits = limits or JointLimits()
        self.max_speed_dps = max_speed_dps
        self.max_accel_dps2 = max_accel_dps2
        pose = self.limits.clamp(start or HeadPose(0.0, 0.0))
        self._pan = _Joint(float(pose.pan), goal=float(pose.pan))
        self._tilt = _Joint(float(pose.tilt), goal=float(pose.tilt))
        self._open = False
        self._torque = False

    def open(self) -> None:
        # Like the real driver: hold where the head is, then take goals.
        self._open = True
        self._torque = True
        self._pan.goal, self._tilt.goal = self._pan.position, self._tilt.position

    def close(self) -> None:
        self._open = False
        self._stop()

    def move_to(self, goal: HeadPose) -> None:
        self._check_open("move_to")
        goal = self.limits.clamp(goal)
        self._pan.goal, self._tilt.goal = float(goal.pan), float(goal.tilt)

    def position(self) -> HeadPose:
        self._check_open("position")
        exact = self.pose_exact()
        return HeadPose(_quantise(exact.pan), _quantise(exact.tilt))

    def set_torque(self, on: bool) -> None:
        self._check_open("set_torque")
        if not on:
            self._stop()
        self._torque = on

    def pose_exact(self) -> HeadPose:
        """The true, unquantised pose: what the camera on the head sees from."""
        return HeadPose(self._pan.position, self._tilt.position)

    def velocity(self) -> HeadPose:
        """Joint speeds in degrees per second (pan, tilt)."""
        return HeadPose(self._pan.velocity, self._tilt.velocity)

    def goal(self) -> HeadPose:
        """The goal the joints are heading to (already clamped to the limits)."""
        return HeadPose(self._pan.goal, self._tilt.goal)

    def step(self, dt: float) -> None:
        """Advance the joints by dt seconds of simulated time."""
        if dt < 0.0:
            raise ValueError(f"dt must not be negative, got {dt}")
        if not (self._open and self._torque):
            return
        for joint in (self._pan, self._tilt):
            joint.advance(dt, self.max_speed_dps, self.max_accel_dps2)

    def _stop(self) -> None:
        # Without torque the servos neither hold speed nor chase a goal; the
        # goal is forgotten so turning torque back on does not lurch.
        self._torque = False
        for joint in (self._pan, self._tilt):
            joint.velocity = 0.0
            joint.goal = joint.position

    def _check_open(self, action: str) -> None:
        if not self._open:
            raise DeviceError(DEVICE, f"{action} before open()", "call open() first")


def _quantise(angle: float) -> float:
    return round(angle / AX12_STEP_DEG) * AX12_STEP_DEG
