"""The follow_face activity: detect, track and centre a face, scanning when none is seen.

Runs as the state's `invoke` activity in its own thread and looks at its
cancellation token between frames, so any new command preempts it at once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import cv2

from geometry import Pinhole
from hardware.depth_protocol import DepthCamera
from hardware.frame_feed import Subscription
from hardware.protocols import Frame, HeadPose, PanTiltHead
from perception.face_detector import FaceDetector
from perception.geometry import Box, Detection
from perception.multi_tracker import MultiTracker, NameOf
from perception.tracker import Track
from states.follow_depth import BodyCheck
from states.head_control import GoalSender, HeadController, SearchScan


@dataclass(frozen=True)
class FollowSettings:
    """Tuning of the follow loop; defaults suit a 30 Hz camera on a servo head."""

    full_scan_every: int = 15  # frames between whole-frame scans while a face is tracked
    tracker: str = "kalman"  # kalman, lk or particle (perception.multi_tracker.TRACKERS)
    confirm_hits: int = 3  # detections before a new face may become the followed one
    # Live cameras: run the whole-frame scan in a worker thread, so the frames it takes
    # (50 ms here) are not lost; its faces join a later frame. Off in the lockstep
    # simulated world, where a seed must give the same session every time.
    background_scan: bool = False
    scan_after_s: float = 1.0  # no face for this long starts the search scan
    search_grow: float = 2.2  # search region around the prediction, in box sizes
    scan_hold_s: float = 3.0  # look where the face went this long before sweeping
    # Kalman process noise per frame. The thesis's Q = 0.01 I (q_position = q_velocity =
    # 0.01) trusts constant velocity so much that a person who turns round is lost;
    # these let the velocity change by ~50 px/s per frame, as a walking person's does.
    q_position: float = 4.0  # px^2
    q_velocity: float = 2500.0  # (px/s)^2
    r: float = 42.25  # px^2, the thesis's 6.5 px detection noise
    # With a depth camera: follow only a face on a person's body (states/follow_depth.py),
    # a depth frame every depth_every-th frame.
    depth: bool = False
    depth_every: int = 6


@dataclass(frozen=True)
class FollowStep:
    """What one frame of following saw and did (for the video overlay and reports)."""

    frame_index: int
    t: float
    pose: HeadPose
    detections: tuple[Detection, ...]
    track: Track | None
    goal: HeadPose | None
    scanning: bool
    tracks: tuple[Track, ...] = ()  # every face tracked on this frame, the followed one too
    names: tuple[tuple[int, str], ...] = ()  # (track id, name) of the tracks recognised
    # follow.depth: the followed person's track, and its head region while no face is
    # followed (the head points there)
    person_id: int | None = None
    body: Box | None = None


class FollowFace:
    """Keeps the followed face in the image centre until cancelled."""

    def __init__(
        self,
        head: PanTiltHead,
        geometry: Pinhole,
        detector: FaceDetector,
        frames: Subscription,
        settings: FollowSettings | None = None,
        on_step: Callable[[FollowStep], None] | None = None,
        tracker: MultiTracker | None = None,
        name_of: NameOf | None = None,
        target_name: str | None = None,
        goals: GoalSender | None = None,
        depth: DepthCamera | None = None,
        on_lost: Callable[[str | None], None] | None = None,
    ):
        """`name_of(track_id, image, box)` names a face (or None); with `target_name`
        the person of that name is followed, else the largest face. `goals`: a started
        GoalSender that talks to the head at its own rate (live heads); without it
        each goal is sent from the frame loop. `depth`: the depth camera, used when
        settings.depth is on; `on_lost(name)` is told when the followed person's body
        is lost (with depth only: without, a face lost for a while is searched for)."""
        self.head = head
        self.geometry = geometry
        self.detector = detector
        self.frames = frames
        self.settings = settings = settings or FollowSettings()
        self.on_step = on_step
        self.goals = goals
        self.on_lost = on_lost
        self.tracker = tracker or MultiTracker(
            settings.tracker,
            {"q": (settings.q_position, settings.q_velocity), "r": settings.r},
            confirm_hits=settings.confirm_hits,
            name_of=name_of,
            target_name=target_name,
        )
        self.bodies = None
        if depth is not None and settings.depth:
            self.bodies = BodyCheck(depth, geometry, settings.depth_every, settings.background_scan)
            self.tracker.may_follow = self.bodies.may_follow
            self.tracker.name_carried = self.bodies.name_on
        self.controller = HeadController(geometry, head.limits)
        self.scan = SearchScan(head.limits, hold_s=settings.scan_hold_s)
        self._scanning = False
        self._last_seen_t: float | None = None
        self._last_seen_pose = HeadPose(0.0, 0.0)
        self._last_direction = 1.0
        self._prev_pose: HeadPose | None = None
        self._count = 0
        self._pool: ThreadPoolExecutor | None = None
        self._scan: Future | None = None
        self._scanner: FaceDetector | None = None

    def run(self, cancelled: threading.Event) -> None:
        try:
            while (frame := self.frames.next(cancelled)) is not None:
                step = self.step(frame)
                if self.on_step is not None:
                    self.on_step(step)
        finally:
            self.frames.close()
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
            if self.bodies is not None:
                self.bodies.close()

    def step(self, frame: Frame) -> FollowStep:
        """One frame; a head that stops answering raises DeviceError (the chart reports it)."""
        pose = self.head.position()
        if self._last_seen_t is None:
            self._last_seen_t, self._last_seen_pose = frame.t, pose
        self._compensate_turn(pose)
        detections = self._detect(frame)
        if self.bodies is not None:
            self.bodies.frame(self._count, pose)
        track = self.tracker.step(frame.t, detections, frame.image)
        body = self._follow_body(track)
        goal = None
        if track is not None:
            self._scanning = False
            if track.detected:
                self._remember(frame.t, pose, track.box.center, track.velocity[0])
            goal = self.controller.goal(track.box.center, pose, track.velocity)
        elif body is not None:
            # the face is turned away or hidden: keep pointing at the person's head
            self._scanning = False
            self._remember(frame.t, pose, body.center, 0.0)
            goal = self.controller.goal(body.center, pose)
        elif frame.t - self._last_seen_t >= self.settings.scan_after_s:
            if not self._scanning:
                self.scan.start(frame.t, self._last_seen_pose, self._last_direction)
                self._scanning = True
            goal = self.scan.goal(frame.t)
        if goal is not None:
            if self.goals is not None:
                self.goals.submit(goal)
            else:
                self.head.move_to(goal)
        self._count += 1
        return FollowStep(
            frame.index,
            frame.t,
            pose,
            tuple(detections),
            track,
            goal,
            self._scanning,
            tuple(self.tracker.tracks_),
            tuple(self.tracker.names_.items()),
            self.bodies.person_id if self.bodies is not None else None,
            body,
        )

    def _follow_body(self, track: Track | None) -> Box | None:
        """With depth: tie the followed face to its person, say when that person is lost,
        and give their head region while no face is followed (else None)."""
        if self.bodies is None:
            return None
        self.bodies.follow(track, tuple(self.tracker.tracks_), self.tracker.names_)
        lost = self.bodies.lost()
        if lost is not None and self.on_lost is not None:
            self.on_lost(lost.name)
        return self.bodies.held_head() if track is None else None

    def _compensate_turn(self, pose: HeadPose) -> None:
        """The head's own turn moves the face in the image; shift the prediction to match."""
        prev, self._prev_pose = self._prev_pose, pose
        region = self.tracker.search_region(1.0)
        if prev is None or region is None or prev == pose:
            return
        u, v = region.center
        dx, dy = self.geometry.shift_for_turn(u, v, pose.pan - prev.pan, pose.tilt - prev.tilt)
        self.tracker.shift(dx, dy)

    def _detect(self, frame: Frame) -> list[Detection]:
        """Regions around every predicted face each frame; the whole (reduced) frame every
        k-th frame, so new faces are found without a full scan making the camera wait."""
        gray = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
        grow = self.settings.search_grow
        regions = self.tracker.search_regions(grow)
        if self.bodies is not None:
            # with depth, faces are looked for in the head regions of people, too (those
            # no tracked face's region covers already)
            heads = [head.scaled(grow) for head in self.bodies.head_regions()]
            regions += [h for h in heads if not any(r.contains(*h.center) for r in regions)]
        periodic = self._count % self.settings.full_scan_every == 0
        if not regions and not self.settings.background_scan:
            return self.detector.detect(gray)  # nothing followed: nothing else to do
        if not regions:
            # Searching: scan in the worker, frame after frame, and take its faces when
            # a scan finishes; meanwhile the frames keep flowing to the head controller.
            return self._background_scan(gray, True, [])
        if not self.settings.background_scan:
            return self.detector.detect(gray) if periodic else self.detector.detect(gray, regions)
        found = self.detector.detect(gray, regions)
        return found + self._background_scan(gray, periodic, found)

    def _background_scan(self, gray, periodic: bool, found: list[Detection]) -> list[Detection]:
        """Faces of the last finished whole-frame scan that the regions did not find; starts
        the next scan every k-th frame."""
        new: list[Detection] = []
        if self._scan is not None and self._scan.done():
            new = [d for d in self._scan.result() if all(d.box.iou(f.box) < 0.3 for f in found)]
            self._scan = None
        if periodic and self._scan is None:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="full-scan")
                # A cascade classifier must not run in two threads at once: the worker
                # has its own.
                d = self.detector
                self._scanner = FaceDetector(
                    d.cascade, d.scale_factor, d.min_neighbors, d.min_size, d.full_frame_scale
                )
            self._scan = self._pool.submit(self._scanner.detect, gray)
        return new

    def _remember(
        self, t: float, pose: HeadPose, centre: tuple[float, float], du_dt: float
    ) -> None:
        """Where the face (or the followed head) was last seen, in head angles, and which
        way it moved in the image, so the scan starts there."""
        left, up = self.geometry.angles_of(*centre)
        self._last_seen_t = t
        self._last_seen_pose = HeadPose(pose.pan + left, pose.tilt + up)
        self._last_direction = 1.0 if du_dt <= 0 else -1.0
