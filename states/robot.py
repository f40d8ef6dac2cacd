"""What the state machine works with: the devices, the frame feed, the detector, a clock.

The composition root (app/) fills it in with real or simulated parts; states/
sees devices only through their protocols.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from geometry import Pinhole
from hardware.depth_protocol import DepthCamera
from hardware.frame_feed import FrameFeed
from hardware.protocols import Camera, Clock, DeviceError, HeadPose, PanTiltHead, Speaker
from perception.face_detector import FaceDetector
from states.background_model import BackgroundModel
from states.classify_object import ObjectAnswer
from states.follow_face import FollowSettings, FollowStep
from states.head_control import GoalSender
from states.people import People

log = logging.getLogger(__name__)

# A head whose position has not changed for this long is not going to reach its goal.
STALL_S = 0.5


class WallClock:
    """Real time, for real devices."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(max(seconds, 0.0))


@dataclass
class Robot:
    """The head's devices and perception, as the state machine needs them."""

    camera: Camera
    head: PanTiltHead
    speaker: Speaker
    frames: FrameFeed
    detector: FaceDetector = field(default_factory=FaceDetector)
    follow: FollowSettings = field(default_factory=FollowSettings)
    clock: Clock = field(default_factory=WallClock)
    park_pose: HeadPose = HeadPose(0.0, -20.0)
    on_follow_step: Callable[[FollowStep], None] | None = None
    # every object looked at (final=False while a scan goes on; True for the answer)
    on_object_seen: Callable[[ObjectAnswer, bool], None] | None = None
    # an activity's progress: (job, done, total); done == total ends the job
    on_job: Callable[[str, int, int], None] | None = None
    depth: DepthCamera | None = None  # for "what is this"
    objects: BackgroundModel | None = None  # the object classifier, made ready from start on
    people: People | None = None  # the face database and its recogniser
    language: str = "en"  # of the replies
    goals: GoalSender | None = None  # live heads: goals sent at a fixed rate by its thread

    @property
    def geometry(self) -> Pinhole:
        return Pinhole.from_fov(self.camera.width, self.camera.height, self.camera.fov_deg)

    def check(self) -> list[str]:
        """Open every device and see that it answers; one message per device that fails."""
        problems = []
        checks = [
            ("camera", self._check_camera),
            ("head", self._check_head),
            ("speaker", self.speaker.open),
            ("face detector", self.detector.load),
        ]
        if self.depth is not None:
            checks.append(("depth camera", self._check_depth))
        if self.objects is not None:
            # in the background (or, for a session nobody watches, waited for here)
            checks.append(("object model", self._check_objects))
        if self.people is not None:
            checks.append(("face database", self.people.load))
        for name, check in checks:
            try:
                check()
            except DeviceError as err:
                problems.append(str(err))
            except (OSError, ValueError, RuntimeError) as err:
                problems.append(f"{name}: {err}")
            except Exception as err:  # unforeseen, but still no start
                # Raised out of the chart's start, it would be swallowed as an event no
                # transition takes, and Eva would start as if the device were ready.
                log.debug("%s check failed", name, exc_info=True)
                problems.append(f"{name}: {type(err).__name__}: {err}")
        return problems

    def _check_camera(self) -> None:
        self.camera.open()
        frame = self.camera.read()
        h, w = frame.image.shape[:2]
        if (w, h) != (self.camera.width, self.camera.height):
            raise DeviceError(
                self.camera.name,
                f"gives {w}x{h} frames, configured for {self.camera.width}x{self.camera.height}",
                fix="set camera.width and camera.height to the camera's size",
            )

    def _check_objects(self) -> None:
        self.objects.start()
        if self.objects.loaded() is not None or not self.objects.background:
            self.objects.model()  # a model that failed to load is a problem at start

    def _check_depth(self) -> None:
        self.depth.open()
        self.depth.read()

    def _check_head(self) -> None:
        self.head.open()
        self.head.set_torque(True)
        self.head.position()

    def park_and_release(self, settle_s: float = 2.0) -> list[str]:
        """Bring the head to rest, turn torque off, close every device; reports, never raises."""
        problems = []
        if self.goals is not None:
            self.goals.stop()  # no follow goal may arrive after the park pose
        steps = [
            ("parking the head", lambda: self._park(settle_s)),
            ("turning torque off", lambda: self.head.set_torque(False)),
            ("closing the head", self.head.close),
            ("closing the camera", self.camera.close),
            ("closing the speaker", self.speaker.close),
        ]
        if self.depth is not None:
            steps.append(("closing the depth camera", self.depth.close))
        if self.people is not None:
            steps.append(("closing the face database", self.people.close))
        for what, action in steps:
            try:
                action()
            except (DeviceError, OSError, RuntimeError) as err:
                problems.append(f"{what}: {err}")
        return problems

    def _park(self, settle_s: float) -> None:
        """Send the park pose and wait until it is reached, the time is up, or the head stalls."""
        self.head.move_to(self.park_pose)
        target = self.head.limits.clamp(self.park_pose)
        step, waited, still = 0.05, 0.0, 0.0
        last = self.head.position()
        while waited < settle_s and still < STALL_S:
            if abs(last.pan - target.pan) < 1.0 and abs(last.tilt - target.tilt) < 1.0:
                return
            self.clock.sleep(step)
            waited += step
            pose = self.head.position()
            still = still + step if pose == last else 0.0
            last = pose
