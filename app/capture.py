"""The live camera thread that keeps only the newest frame, and the pipeline's counters.

The camera never waits for perception: the capture thread publishes each frame
to a non-lockstep FrameFeed, and the follow activity takes the newest one.
PipelineMeter counts frames in, frames tracked (taken by the activity), the
end-to-end latency from capture to the head goal being sent, and CPU use.
`measure_pipeline` runs the whole loop on the simulated world in real time
(`eva bench pipeline`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from hardware.frame_feed import FrameFeed
from hardware.protocols import DeviceError, Frame

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PipelineStats:
    frames_in: int
    frames_tracked: int
    tracked_fraction: float
    latency_ms_p50: float | None  # None: no frame was tracked, so no latency was measured
    latency_ms_p95: float | None
    cpu_percent: float  # of one core; up to 100 x cores

    def as_dict(self) -> dict:
        return {k: round(v, 4) if isinstance(v, float) else v for k, v in asdict(self).items()}


class PipelineMeter:
    """Counts frames in and tracked, and the capture -> goal-sent latency of each tracked frame."""

    def __init__(self):
        self._lock = threading.Lock()
        self._captured: dict[int, float] = {}
        self._latency_ms: list[float] = []
        self.frames_in = 0
        self.frames_tracked = 0
        self._wall0 = time.monotonic()
        self._cpu0 = time.process_time()

    def frame_in(self, frame: Frame) -> None:
        with self._lock:
            self.frames_in += 1
            self._captured[frame.index] = time.monotonic()

    def tracked(self, frame_index: int) -> None:
        """The activity finished this frame (its goal, if any, has been sent)."""
        done = time.monotonic()
        with self._lock:
            captured = self._captured.pop(frame_index, None)
            # Frames older than this one were dropped; forget their capture times.
            for index in [i for i in self._captured if i < frame_index]:
                del self._captured[index]
            if captured is None:
                return
            self.frames_tracked += 1
            self._latency_ms.append(1000.0 * (done - captured))

    def stats(self) -> PipelineStats:
        with self._lock:
            wall = time.monotonic() - self._wall0
            cpu = time.process_time() - self._cpu0
            p50 = p95 = None
            if self._latency_ms:
                p50, p95 = (float(p) for p in np.percentile(self._latency_ms, [50, 95]))
            return PipelineStats(
                frames_in=self.frames_in,
                frames_tracked=self.frames_tracked,
                tracked_fraction=self.frames_tracked / max(self.frames_in, 1),
                latency_ms_p50=p50,
                latency_ms_p95=p95,
                cpu_percent=100.0 * cpu / max(wall, 1e-9),
            )


class CaptureThread:
    """Reads frames from `read` (at most every `period_s`) and publishes the newest one."""

    def __init__(
        self,
        read: Callable[[], Frame],
        feed: FrameFeed,
        meter: PipelineMeter | None = None,
        period_s: float = 0.0,
    ):
        if feed.lockstep:
            raise ValueError("the capture thread needs a live (non-lockstep) frame feed")
        self.read = read
        self.feed = feed
        self.meter = meter
        self.period_s = period_s
        self.error: DeviceError | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="capture", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                frame = self.read()
            except DeviceError as err:
                log.warning("%s", err)
                self.error = err
                return
            if self.meter is not None:
                self.meter.frame_in(frame)
            self.feed.publish(frame)
            if self.period_s > 0:
                next_t += self.period_s
                self._stop.wait(max(next_t - time.monotonic(), 0.0))


def measure_pipeline(
    seconds: float = 60.0,
    fps: float = 30.0,
    seed: int = 0,
    alongside: Callable[[threading.Event], dict] | None = None,
    depth: bool = False,
) -> dict:
    """Follow the walking person of the simulated world in real time; the issue's figures.

    `alongside`, if given, runs in a thread of its own while the loop is measured (e.g.
    speech decoding) until the event it is handed is set; its figures join the result.
    `depth`: follow with follow.depth on, the simulated depth camera seeing the world.
    """
    from app.preload import preload
    from app.tabletop import make_table_scene
    from geometry import Pinhole
    from hardware.sim import SimulatedCamera, walk_scenario
    from hardware.sim.depth import SimulatedDepthCamera
    from perception.face_detector import FaceDetector
    from states.follow_face import FollowFace, FollowSettings

    preload()  # as a session has them by the time it follows, not at the first face

    world = walk_scenario(seed)
    world.table = make_table_scene(seed=seed)  # the demo's room: the camera draws the table too
    camera = SimulatedCamera(world, 640, 480)
    camera.open()
    head = world.head
    head.open()
    head.set_torque(True)
    sensor = None
    if depth:
        sensor = SimulatedDepthCamera(
            world.table, head.position, now=lambda: world.t, world=world, seed=seed
        )
        sensor.open()
    feed = FrameFeed(lockstep=False)
    meter = PipelineMeter()
    follow = FollowFace(
        head,
        Pinhole.from_fov(camera.width, camera.height, camera.fov_deg),
        FaceDetector(),
        feed.subscribe(),
        FollowSettings(background_scan=True, depth=depth),
        on_step=lambda step: meter.tracked(step.frame_index),
        depth=sensor,
    )

    def read() -> Frame:
        world.step(1.0 / fps)
        frame = camera.read()
        # Latency is measured on the wall clock; the tracker's time is the world's.
        return frame

    cancelled = threading.Event()
    activity = threading.Thread(target=follow.run, args=(cancelled,), daemon=True)
    activity.start()
    capture = CaptureThread(read, feed, meter, period_s=1.0 / fps)
    capture.start()
    other: dict = {}
    done = threading.Event()
    worker = None
    if alongside is not None:
        worker = threading.Thread(target=lambda: other.update(alongside(done)), daemon=True)
        worker.start()
    time.sleep(seconds)
    capture.stop()
    stats = meter.stats()
    done.set()
    cancelled.set()
    activity.join(timeout=2.0)
    if worker is not None:
        worker.join(timeout=10.0)
    figures = stats.as_dict()
    figures.update(other)
    figures["naive_ms_per_frame"] = round(naive_ms_per_frame(camera), 2)
    return figures


def naive_ms_per_frame(camera, frames: int = 10) -> float:
    """Full-frame Viola-Jones at full resolution on every frame: what the schedule avoids."""
    from perception.face_detector import FaceDetector

    detector = FaceDetector(full_frame_scale=1.0)
    detector.load()
    grays = [cv2.cvtColor(camera.read().image, cv2.COLOR_BGR2GRAY) for _ in range(frames)]
    start = time.perf_counter()
    for gray in grays:
        detector.detect(gray)
    return 1000.0 * (time.perf_counter() - start) / frames
