"""The learn_person activity (enroll a person by name), who_am_i, and naming followed faces.

LearnPerson follows the FollowFace pattern: `run(cancelled)` loops over frames
from a Subscription. It keeps a crop only from frames with exactly one confirmed
face (Starke et al.'s filter) that is sharp, large and frontal enough; with N
crops it trains the recogniser on everyone, then stores the person and the
model's metadata in one transaction. Cancelled before that, it adds nothing.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from facedb.store import FaceDB, StoredFace
from hardware.frame_feed import Subscription
from hardware.protocols import Frame
from perception.face_crops import FaceCrop, FaceCropper
from perception.face_detector import FaceDetector
from perception.face_filter import FaceFilter
from perception.geometry import Box
from perception.recognizer import NO_FACE, UNKNOWN, FaceRecognizer
from states.replies import say


@dataclass(frozen=True)
class LearnSettings:
    """Enrollment tuning; 50 images per person as in the thesis."""

    images: int = 50
    min_sharpness: float = 30.0  # variance of the Laplacian below this is blur
    min_face_px: int = 48  # smaller faces carry too little detail for 100x100 crops
    max_roll_deg: float = 20.0
    max_off_centre: float = 0.15  # eye midpoint off the box centre (turned head)
    every_nth: int = 2  # consecutive frames are near-copies; spread crops over time


@dataclass(frozen=True)
class LearnResult:
    name: str
    added: bool
    images: int  # crops collected (stored only if added)
    rejected: int  # confirmed single faces rejected for quality
    recognizer: FaceRecognizer | None  # trained on everyone, the new person included


def reject_reason(crop: FaceCrop, settings: LearnSettings) -> str | None:
    """Why a crop is unfit for enrollment, or None if it is fit."""
    if crop.face_px < settings.min_face_px:
        return "tiny"
    if crop.sharpness < settings.min_sharpness:
        return "blurred"
    if crop.eyes_found and (
        abs(crop.roll_deg) > settings.max_roll_deg or crop.off_centre > settings.max_off_centre
    ):
        return "pose"
    return None


def train(
    db: FaceDB, method: str, extra: tuple[list[np.ndarray], list[str]] = ([], [])
) -> FaceRecognizer | None:
    """A recogniser trained on every stored crop plus `extra`; None while nobody is known."""
    images, names = db.faces()
    images, names = images + list(extra[0]), names + list(extra[1])
    if not images:
        return None
    return FaceRecognizer(method).fit(images, names)


class LearnPerson:
    """Collects crops of the one person in view and enrolls them under `name`."""

    def __init__(
        self,
        name: str,
        db: FaceDB,
        detector: FaceDetector,
        frames: Subscription,
        method: str = "lbph",
        merge: bool = False,
        settings: LearnSettings | None = None,
        cropper: FaceCropper | None = None,
        on_progress: Callable[[int, int], None] | None = None,
    ):
        self.name = name
        self.db = db
        self.detector = detector
        self.frames = frames
        self.method = method
        self.merge = merge
        self.settings = settings or LearnSettings()
        self.cropper = cropper or FaceCropper()
        self.on_progress = on_progress
        self.filter = FaceFilter()
        self.crops: list[StoredFace] = []
        self.rejected = 0
        self.result: LearnResult | None = None

    def run(self, cancelled: threading.Event) -> LearnResult:
        try:
            if not self.merge:  # a name the database refuses: before anyone poses for it
                self.db.new_name(self.name)
            count = 0
            while len(self.crops) < self.settings.images:
                frame = self.frames.next(cancelled)
                if frame is None:
                    return self._finish(added=False, recognizer=None)
                if count % self.settings.every_nth == 0:
                    self.step(frame)
                count += 1
        finally:
            self.frames.close()
        if cancelled.is_set():
            return self._finish(added=False, recognizer=None)
        images = [c.image for c in self.crops]
        recognizer = train(self.db, self.method, (images, [self.name] * len(images)))
        if cancelled.is_set():  # preempted while training: still nothing stored
            return self._finish(added=False, recognizer=None)
        self.db.add(
            self.name,
            self.crops,
            merge=self.merge,
            model={
                "method": recognizer.method_,
                "threshold": recognizer.threshold_,
                "trained_at": time.time(),
                "people": len(recognizer.classes_),
            },
        )
        return self._finish(added=True, recognizer=recognizer)

    def step(self, frame: Frame) -> None:
        """Look at one frame; keep its face crop if it is the only confirmed face and fit."""
        gray = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
        confirmed = self.filter.confirmed(self.detector.detect(gray))
        if len(confirmed) != 1 or not confirmed[0].detected:
            return
        crop = self.cropper.crop(gray, confirmed[0].box)
        if reject_reason(crop, self.settings) is not None:
            self.rejected += 1
            return
        self.crops.append(
            StoredFace(crop.image, source=f"camera frame {frame.index}", quality=crop.sharpness)
        )
        if self.on_progress is not None:
            self.on_progress(len(self.crops), self.settings.images)

    def _finish(self, added: bool, recognizer: FaceRecognizer | None) -> LearnResult:
        self.result = LearnResult(self.name, added, len(self.crops), self.rejected, recognizer)
        return self.result


@dataclass(frozen=True)
class WhoAmI:
    """The answer to "who am I": a name, UNKNOWN or NO_FACE, and the sentence to say."""

    name: str

    def sentence(self, language: str = "en") -> str:
        if self.name == NO_FACE:
            return say(language, "no_face")
        if self.name == UNKNOWN:
            return say(language, "unknown_person")
        return say(language, "you_are", name=self.name)


def who_am_i(
    frames: Iterable[Frame],
    detector: FaceDetector,
    recognizer: FaceRecognizer | None,
    cropper: FaceCropper | None = None,
) -> WhoAmI:
    """The majority answer over a few frames for the largest face in each."""
    cropper = cropper or FaceCropper()
    votes: Counter[str] = Counter()
    for frame in frames:
        gray = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
        found = detector.detect(gray)
        if not found:
            votes[NO_FACE] += 1
        elif recognizer is None:
            votes[UNKNOWN] += 1
        else:
            box = max(found, key=lambda d: d.box.area).box
            votes[recognizer.identify([cropper.crop(gray, box).image])[0].name] += 1
    if not votes:
        return WhoAmI(NO_FACE)
    faces = Counter({k: v for k, v in votes.items() if k != NO_FACE})
    # Any frame with a face beats frames without: the person may have blinked or turned.
    return WhoAmI((faces or votes).most_common(1)[0][0])


class Identifier:
    """Names tracked faces, keeping each track's identity through frames where recognition fails.

    Per track, every name heard so far has a score that decays by `decay` per
    observation and gains 1 when recognition names it (cob_people_detection's
    tracker votes the same way). Track ids come from any tracker.
    """

    def __init__(
        self,
        recognizer: FaceRecognizer,
        decay: float = 0.8,
        min_score: float = 1.0,
        cropper: FaceCropper | None = None,
    ):
        self.recognizer = recognizer
        self.decay = decay
        self.min_score = min_score
        self.cropper = cropper or FaceCropper()
        self._votes: dict[Hashable, dict[str, float]] = {}

    def observe(self, track_id: Hashable, gray: np.ndarray, box: Box) -> str:
        """Recognise the face in `box` of the grey frame and return the track's current name."""
        name = self.recognizer.identify([self.cropper.crop(gray, box).image])[0].name
        return self.vote(track_id, name)

    def vote(self, track_id: Hashable, name: str) -> str:
        votes = self._votes.setdefault(track_id, {})
        for key in votes:
            votes[key] *= self.decay
        if name != NO_FACE:
            votes[name] = votes.get(name, 0.0) + 1.0
        return self.name_of(track_id)

    def name_of(self, track_id: Hashable) -> str:
        """The track's best-supported name, UNKNOWN until one has enough support."""
        votes = self._votes.get(track_id)
        if not votes:
            return UNKNOWN
        best = max(votes, key=votes.get)
        return best if votes[best] >= self.min_score else UNKNOWN

    def forget(self, track_id: Hashable) -> None:
        self._votes.pop(track_id, None)
