"""Turning pixel errors into pan/tilt goals, and the search scan when no face is seen.

Pinhole geometry (geometry.Pinhole): a point at horizontal pixel u lies
atan((cx - u) / fx) to the left of the optical axis, with fx = (W / 2) / tan(hfov / 2);
pan is positive to the left and tilt positive up, so a face left of / above the
centre raises pan / tilt.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from geometry import Pinhole
from hardware.protocols import DeviceError, HeadPose, JointLimits, PanTiltHead


class HeadController:
    """Points the head at an image position: a goal from the pixel error, with a dead band."""

    def __init__(
        self,
        geometry: Pinhole,
        limits: JointLimits,
        deadband: float = 0.03,
        lead_s: float = 0.1,
    ):
        self.geometry = geometry
        self.limits = limits
        self.deadband = deadband
        self.lead_s = lead_s

    def goal(
        self, target: tuple[float, float], pose: HeadPose, velocity: tuple[float, float] = (0, 0)
    ) -> HeadPose | None:
        """The pose that centres `target` (px, seen at `pose`), or None inside the dead band.

        The target is led by `velocity` (px/s) for `lead_s`, the time the head takes
        to answer, so a walking person is not chased from behind.
        """
        u = target[0] + velocity[0] * self.lead_s
        v = target[1] + velocity[1] * self.lead_s
        g = self.geometry
        if abs(u - g.cx) <= self.deadband * g.width and abs(v - g.cy) <= self.deadband * g.height:
            return None
        left, up = g.angles_of(u, v)
        return self.limits.clamp(HeadPose(pan=pose.pan + left, tilt=pose.tilt + up))


class SearchScan:
    """Where to look when the face is lost: first where it went, then sweep the pan range.

    A pure function of the time since the scan started, so it is repeatable.
    """

    def __init__(
        self,
        limits: JointLimits,
        speed_dps: float = 45.0,
        hold_s: float = 2.0,
        tilt: float = 5.0,
        overshoot_deg: float = 20.0,
    ):
        self.limits = limits
        self.speed_dps = speed_dps
        self.hold_s = hold_s
        self.tilt = tilt
        self.overshoot_deg = overshoot_deg
        self._start_t = 0.0
        self._first: HeadPose = HeadPose(0.0, tilt)
        self._direction = 1.0

    def start(self, t: float, last_seen: HeadPose, direction: float) -> None:
        """Begin at time t; the face was last seen at `last_seen`, moving `direction` (+1 left)."""
        self._start_t = t
        self._direction = 1.0 if direction >= 0 else -1.0
        self._first = self.limits.clamp(
            HeadPose(last_seen.pan + self._direction * self.overshoot_deg, last_seen.tilt)
        )

    def goal(self, t: float) -> HeadPose:
        elapsed = t - self._start_t
        if elapsed < self.hold_s:
            return self._first
        lo, hi = self.limits.pan_min, self.limits.pan_max
        span = hi - lo
        if span <= 0:
            return self.limits.clamp(HeadPose(lo, self.tilt))
        # Sweep as a triangle wave that starts at the hold pose and first keeps going
        # the way the face went, bouncing between the pan limits.
        travel = (elapsed - self.hold_s) * self.speed_dps
        offset = (self._first.pan - lo) if self._direction > 0 else (hi - self._first.pan)
        phase = (offset + travel) % (2 * span)
        along = phase if phase <= span else 2 * span - phase
        pan = lo + along if self._direction > 0 else hi - along
        return self.limits.clamp(HeadPose(pan, self.tilt))


class GoalSender:
    """Sends the newest goal to the head at its own fixed rate; each replaces the previous one.

    The follow loop runs at the camera's pace and only `submit`s; this thread talks
    to the servos, so a slow bus never holds up a frame. A DeviceError on the bus
    is kept and raised by the next `submit`, so the activity still reports it.
    """

    def __init__(self, head: PanTiltHead, rate_hz: float = 100.0):
        if rate_hz <= 0:
            raise ValueError(f"goal rate must be > 0 Hz, got {rate_hz}")
        self.head = head
        self.rate_hz = rate_hz
        self.sent = 0
        self.error_: DeviceError | None = None
        self._goal: HeadPose | None = None
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="head-goals", daemon=True)
        self._on_sent: Callable[[HeadPose], None] | None = None

    def start(self, on_sent: Callable[[HeadPose], None] | None = None) -> None:
        self._on_sent = on_sent
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)

    def submit(self, goal: HeadPose) -> None:
        """Replace the pending goal (a goal not yet sent is dropped: it is out of date)."""
        if self.error_ is not None:
            error, self.error_ = self.error_, None
            raise error
        with self._cond:
            self._goal = goal
            self._cond.notify_all()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            with self._cond:
                while self._goal is None and not self._stop.is_set():
                    self._cond.wait(period)
                goal, self._goal = self._goal, None
            if goal is None:
                continue
            try:
                self.head.move_to(goal)
            except DeviceError as err:
                self.error_ = err
            else:
                self.sent += 1
                if self._on_sent is not None:
                    self._on_sent(goal)
            # Fixed rate: at most one goal per period, however often goals arrive.
            next_t = max(next_t + period, time.monotonic())
            self._stop.wait(max(next_t - time.monotonic(), 0.0))
