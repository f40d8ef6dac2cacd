"""Hands camera frames from the capture loop to the activity that is consuming them.

Two modes, one interface for the activity:
- live: the producer never waits; the consumer always gets the newest frame, and
  frames it was too slow for are dropped (and counted);
- lockstep (the simulated world): the producer waits until the consumer has
  finished each frame, so a simulated session is repeatable frame by frame.
"""

from __future__ import annotations

import threading
import time

from hardware.protocols import DeviceError, Frame

# How long a consumer may block the simulated world before the run is failed as hung.
LOCKSTEP_TIMEOUT_S = 30.0
# How often a waiting consumer looks at its cancellation token.
POLL_S = 0.005


class Subscription:
    """A consumer's handle: `next()` gives frames until cancelled; `close()` lets go."""

    def __init__(self, feed: FrameFeed):
        self._feed = feed
        self.last_index = -1
        self.closed = False
        self.dropped = 0

    def next(self, cancelled: threading.Event) -> Frame | None:
        """The next frame newer than the last one taken, or None once cancelled or closed.

        Calling it again means the previous frame is finished (lockstep acknowledges it).
        """
        feed = self._feed
        with feed._cond:
            feed._done_index = self.last_index
            feed._cond.notify_all()
            while not cancelled.is_set() and not self.closed:
                frame = feed._latest
                if frame is not None and frame.index > self.last_index:
                    if self.last_index >= 0:
                        self.dropped += frame.index - self.last_index - 1
                    self.last_index = frame.index
                    return frame
                feed._cond.wait(POLL_S)
            return None

    def close(self) -> None:
        feed = self._feed
        with feed._cond:
            self.closed = True
            if feed._subscriber is self:
                feed._subscriber = None
            feed._cond.notify_all()


class FrameFeed:
    """One producer, at most one consumer at a time (the running activity)."""

    def __init__(self, lockstep: bool = False):
        self.lockstep = lockstep
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._subscriber: Subscription | None = None
        self._done_index = -1

    @property
    def latest(self) -> Frame | None:
        return self._latest

    def subscribe(self) -> Subscription:
        """Register the consumer now, before its thread starts, so no frame slips past it."""
        with self._cond:
            if self._subscriber is not None:
                self._subscriber.closed = True
            self._subscriber = Subscription(self)
            self._done_index = -1
            self._cond.notify_all()
            return self._subscriber

    def publish(self, frame: Frame) -> None:
        """Offer a frame; in lockstep, return only when the consumer has finished it."""
        with self._cond:
            self._latest = frame
            self._cond.notify_all()
            if not self.lockstep:
                return
            deadline = time.monotonic() + LOCKSTEP_TIMEOUT_S
            while (sub := self._subscriber) is not None and not sub.closed:
                if self._done_index >= frame.index:
                    return
                if time.monotonic() > deadline:
                    raise DeviceError(
                        "frame feed", f"the activity did not finish frame {frame.index} in time"
                    )
                self._cond.wait(POLL_S)
