"""The classify_object activity ("what is this?") and the find-object scan.

Capture (a few depth frames averaged per pixel, which halves the noise of four)
-> segment the table and the object in front of the head -> ESF -> random forest
-> an answer: a label with its probability, or "no object" (never a guess on a
cloud where nothing stands in front of the head). Both activities look at their
cancellation token between frames, so a new command preempts them.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from hardware.depth_protocol import DepthCamera, DepthFrame
from hardware.protocols import Clock, HeadPose, PanTiltHead
from perception.object_classifier import Prediction
from perception.pointcloud import Cloud, CloudError
from perception.segmentation import SegmentSettings, object_in_front, outline_directions, segment
from states.replies import say


class Classifier(Protocol):
    """What the activity needs of a model: a prediction for one object's points."""

    def classify(self, points: np.ndarray) -> Prediction: ...


@dataclass(frozen=True)
class ClassifySettings:
    frames: int = 3  # depth frames averaged per capture
    min_points: int = 150  # fewer object points than this is "no object"
    segmentation: SegmentSettings = SegmentSettings()


@dataclass(frozen=True)
class ObjectAnswer:
    """What the head saw in front of it: `label` None means no object was found."""

    label: str | None
    probability: float = 0.0
    points: int = 0
    pose: HeadPose | None = None
    reason: str = ""
    # where the object is seen, degrees right of and below the optical axis
    offset_deg: tuple[float, float] = (0.0, 0.0)
    # the object's outline (convex hull of its points), degrees right of and below the
    # axis, so any camera on the head can draw it: the overlay's highlight
    outline_deg: tuple[tuple[float, float], ...] = ()
    seen_from: HeadPose | None = None  # the head's pose when the outline was seen

    @property
    def found(self) -> bool:
        return self.label is not None

    def sentence(self, language: str = "en") -> str:
        if self.label is None:
            return say(language, "no_object")
        return say(language, "this_is", object=self.label, percent=round(100 * self.probability))


def average_frames(frames: Sequence[DepthFrame]) -> Cloud:
    """Per-pixel mean of organised frames (a pixel missing in all of them stays NaN)."""
    stack = np.stack([f.points for f in frames]).astype(np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels are expected
        mean = np.nanmean(stack, axis=0)
    height, width = mean.shape[:2]
    colors = frames[-1].colors
    return Cloud(
        mean.reshape(-1, 3),
        None if colors is None else colors.reshape(-1, 3),
        width=width,
        height=height,
    )


def classify_cloud(
    cloud: Cloud, model: Classifier, settings: ClassifySettings | None = None
) -> ObjectAnswer:
    """Segment `cloud`, pick the object in front of the head and classify it."""
    settings = settings or ClassifySettings()
    try:
        segmentation = segment(cloud, settings.segmentation)
    except CloudError as err:
        return ObjectAnswer(None, reason=str(err))
    target = object_in_front(segmentation)
    if target is None or len(target) < settings.min_points:
        return ObjectAnswer(None, reason="nothing stands on the table in front of the head")
    points = cloud.points[target.indices]
    prediction = model.classify(points)
    x, y, z = target.centroid
    offset = (float(np.degrees(np.arctan2(x, z))), float(np.degrees(np.arctan2(y, z))))
    return ObjectAnswer(
        prediction.label,
        prediction.probability,
        len(target),
        offset_deg=offset,
        outline_deg=outline_directions(points),
    )


class ClassifyObject:
    """One look: capture, classify, report the answer through `on_answer`."""

    def __init__(
        self,
        camera: DepthCamera,
        model: Classifier,
        settings: ClassifySettings | None = None,
        on_answer: Callable[[ObjectAnswer], None] | None = None,
        head: PanTiltHead | None = None,
        on_look: Callable[[ObjectAnswer], None] | None = None,
    ):
        """`on_look` hears every look's answer as it is made (the overlay draws it); a
        scan looks many times before `on_answer` hears the one it settles on."""
        self.camera = camera
        self.model = model
        self.settings = settings or ClassifySettings()
        self.on_answer = on_answer
        self.head = head
        self.on_look = on_look

    def run(self, cancelled: threading.Event) -> None:
        answer = self.look(cancelled)
        if answer is not None and self.on_answer is not None:
            self.on_answer(answer)

    def look(self, cancelled: threading.Event | None = None) -> ObjectAnswer | None:
        """The answer for what is in front of the head now; None when cancelled meanwhile."""
        frames = []
        for _ in range(self.settings.frames):
            if cancelled is not None and cancelled.is_set():
                return None
            frames.append(self.camera.read())
        answer = classify_cloud(average_frames(frames), self.model, self.settings)
        pose = self.head.position() if self.head is not None else None
        answer = replace(answer, pose=pose, seen_from=pose)
        if self.on_look is not None:
            self.on_look(answer)
        return answer


def scan_poses(head: PanTiltHead, pan_step_deg: float = 20.0, tilts: Sequence[float] = (-25.0,)):
    """Poses covering the head's pan range at the given (downward) tilts."""
    limits = head.limits
    pans = np.arange(limits.pan_min, limits.pan_max + 1e-9, pan_step_deg)
    return [limits.clamp(HeadPose(float(p), float(t))) for t in tilts for p in pans]


class FindObject:
    """Scans the head's range, classifies at each pose and points the head at the best match.

    `on_answer` gets the best answer for `target` (found) or a not-found answer.
    """

    def __init__(
        self,
        target: str,
        look: ClassifyObject,
        head: PanTiltHead,
        clock: Clock,
        poses: Sequence[HeadPose] | None = None,
        min_probability: float = 0.4,
        settle_tolerance_deg: float = 1.0,
        timeout_s: float = 5.0,
        on_answer: Callable[[ObjectAnswer], None] | None = None,
    ):
        self.target = target
        self.look = look
        self.head = head
        self.clock = clock
        self.poses = list(poses) if poses is not None else scan_poses(head)
        self.min_probability = min_probability
        self.settle_tolerance_deg = settle_tolerance_deg
        self.timeout_s = timeout_s
        self.on_answer = on_answer

    def run(self, cancelled: threading.Event) -> None:
        answer = self.find(cancelled)
        if answer is not None and self.on_answer is not None:
            self.on_answer(answer)

    def find(self, cancelled: threading.Event) -> ObjectAnswer | None:
        """The best sighting of the target, the head turned to face it; None when cancelled."""
        best: ObjectAnswer | None = None
        for pose in self.poses:
            if not self._go(pose, cancelled):
                return None
            answer = self.look.look(cancelled)
            if answer is None:
                return None
            if answer.label != self.target or answer.probability < self.min_probability:
                continue
            # equally sure sightings: prefer the one nearest the image centre
            key = (round(answer.probability, 2), -np.hypot(*answer.offset_deg))
            if best is None or key > (round(best.probability, 2), -np.hypot(*best.offset_deg)):
                right, down = answer.offset_deg
                aim = self.head.limits.clamp(HeadPose(pose.pan - right, pose.tilt - down))
                best = replace(answer, pose=aim)
        if best is None:
            return ObjectAnswer(None, reason=f"no {self.target} in the head's range")
        if not self._go(best.pose, cancelled):
            return None
        return best

    def _go(self, pose: HeadPose, cancelled: threading.Event) -> bool:
        """Move and wait until the head is there (or the timeout); False when cancelled."""
        self.head.move_to(pose)
        start = self.clock.now()
        while not cancelled.is_set():
            at = self.head.position()
            close = max(abs(at.pan - pose.pan), abs(at.tilt - pose.tilt))
            if close <= self.settle_tolerance_deg or self.clock.now() - start > self.timeout_s:
                return True
            self.clock.sleep(0.05)
        return False

    def sentence(self, answer: ObjectAnswer, language: str = "en") -> str:
        if answer.found:
            return say(language, "here_is", object=answer.label)
        return say(language, "not_found", object=self.target)
