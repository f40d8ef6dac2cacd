"""Time for an activity, told by the camera frames it takes.

An activity that waits (for the head to settle, for the next depth capture)
waits for frames: in the lockstep simulated world the world moves on exactly as
far as the activity waits, so a seed still gives the same session; on live
devices frames arrive in real time, so it is the wall clock.
"""

from __future__ import annotations

import threading

from hardware.depth_protocol import DepthCamera, DepthFrame
from hardware.frame_feed import Subscription
from hardware.protocols import DeviceError


class Cancelled(Exception):
    """The activity was preempted while it waited."""


class FrameClock:
    """`now()` is the time of the last frame taken; `sleep(s)` takes frames for s seconds."""

    def __init__(self, frames: Subscription, cancelled: threading.Event, start: float = 0.0):
        self.frames = frames
        self.cancelled = cancelled
        self._t = start

    def now(self) -> float:
        return self._t

    def tick(self) -> None:
        """Wait for the next frame; raises Cancelled when preempted instead."""
        frame = self.frames.next(self.cancelled)
        if frame is None:
            raise Cancelled()
        self._t = frame.t

    def sleep(self, seconds: float) -> None:
        deadline = self._t + seconds
        self.tick()
        while self._t < deadline:
            self.tick()


class FrameSynchronisedDepth:
    """A depth camera read once per colour frame, so captures keep the session's pace."""

    def __init__(self, camera: DepthCamera, clock: FrameClock):
        self.camera = camera
        self.clock = clock
        self.name = camera.name

    def open(self) -> None:
        self.camera.open()

    def read(self) -> DepthFrame:
        try:
            self.clock.tick()
        except Cancelled:
            raise DeviceError(self.name, "capture cancelled") from None
        return self.camera.read()

    def close(self) -> None:
        self.camera.close()
