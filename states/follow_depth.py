"""Depth for the follow loop (follow.depth): which tracked faces lie on a person's body.

A depth frame and its people cost some 30-40 ms, more than a 30 Hz frame has, so one is
taken every `every`-th frame: in the frame loop in the lockstep simulated world (a seed
gives the same session every time), in a worker thread on live cameras (the frames it
takes are not lost). A face is judged against the head regions of the last depth frame,
moved by the head's turn since that frame. A depth camera that fails or gives a frame
that is no use (all NaN, not a grid) is named once in the log, and until a good frame
comes every face is judged on colour alone, as without depth.
"""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor

from geometry import Pinhole
from hardware.depth_protocol import DepthCamera
from hardware.protocols import DeviceError, HeadPose
from perception.face_body import FaceBody
from perception.pointcloud import CloudError
from perception.tracker import Track

log = logging.getLogger(__name__)

# (head pose at the depth frame, its fusion) or the reason the frame was no use
_Measured = tuple[HeadPose, FaceBody | None, Exception | None]


class BodyCheck:
    """`may_follow(track)`: the tracked face is on a person (MultiTracker's hook)."""

    def __init__(
        self,
        depth: DepthCamera,
        geometry: Pinhole,
        every: int = 6,
        background: bool = False,
    ):
        self.depth = depth
        self.geometry = geometry
        self.every = every
        self.background = background
        self._now = HeadPose(0.0, 0.0)
        self._held: _Measured | None = None
        self._warned = False
        self._pool: ThreadPoolExecutor | None = None
        self._job: Future | None = None

    def frame(self, count: int, pose: HeadPose) -> None:
        """The loop's count-th frame, seen from `pose`: take a depth frame when it is due.
        The depth frame is taken as seen from this pose too: the worker does not ask the
        head (a live head's bus is the frame loop's and the goal sender's)."""
        self._now = pose
        due = count % self.every == 0
        if not self.background:
            if due:
                self._hold(self._measure(pose))
            return
        if self._job is not None and self._job.done():
            self._hold(self._job.result())
            self._job = None
        if due and self._job is None:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="follow-depth")
            self._job = self._pool.submit(self._measure, pose)

    def may_follow(self, track: Track) -> bool:
        if self._held is None:
            return False  # the first depth frame is still being measured
        at, fusion, _ = self._held
        if fusion is None:
            return True  # no use: colour alone
        u, v = track.box.center
        # where the face was in the image when the depth frame was taken
        du, dv = self.geometry.shift_for_turn(
            u, v, at.pan - self._now.pan, at.tilt - self._now.tilt
        )
        return fusion.on_body(track.box.shifted(du, dv))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def _measure(self, pose: HeadPose) -> _Measured:
        fusion = FaceBody(self.geometry)
        try:
            fusion.update(self.depth.read().points)
        except (DeviceError, CloudError) as err:
            return pose, None, err
        return pose, fusion, None

    def _hold(self, measured: _Measured) -> None:
        self._held = measured
        err = measured[2]
        if err is not None and not self._warned:
            self._warned = True
            log.warning("%s: following on colour alone until a good depth frame comes", err)
