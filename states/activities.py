"""The long-running activities of the chart, built for one run each.

Each builder takes the robot, the frames the activity may take and the command's
slots, and returns `run(cancelled) -> sentence | None`: what Eva says when the
activity has finished by itself (following never does).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping

from hardware.frame_feed import Subscription
from hardware.protocols import DeviceError
from states.background_model import ModelNotReady
from states.classify_object import ClassifyObject, FindObject
from states.follow_face import FollowFace
from states.frame_clock import FrameClock, FrameSynchronisedDepth
from states.learn_person import LearnPerson, who_am_i
from states.replies import lost_sentence, say
from states.robot import Robot

# Frames "who am I" looks at: enough to outvote a blink, short enough to feel instant.
WHO_AM_I_FRAMES = 5

Run = Callable[[threading.Event], "str | None"]


def follow(robot: Robot, frames: Subscription, slots: Mapping[str, str]) -> Run:
    activity = FollowFace(
        head=robot.head,
        geometry=robot.geometry,
        detector=robot.detector,
        frames=frames,
        settings=robot.follow,
        on_step=robot.on_follow_step,
        name_of=robot.people.namer() if robot.people is not None else None,
        target_name=slots.get("name"),
        goals=robot.goals,
        depth=robot.depth,
        on_lost=lambda name: robot.speaker.say(lost_sentence(robot.language, name)),
    )

    def run(cancelled: threading.Event) -> None:
        activity.run(cancelled)

    return run


def classify(robot: Robot, frames: Subscription, slots: Mapping[str, str]) -> Run:
    """What is this (no slot) or find <object>: answers with a sentence."""

    def run(cancelled: threading.Event) -> str | None:
        if robot.depth is None or robot.objects is None:
            raise DeviceError("depth camera", "none is configured", fix="set objects.depth")
        try:
            model = robot.objects.model()
        except ModelNotReady:
            return say(robot.language, "still_learning_objects")
        clock = FrameClock(frames, cancelled, start=robot.clock.now())
        depth = FrameSynchronisedDepth(robot.depth, clock)
        seen = robot.on_object_seen or (lambda answer, final: None)
        if "object" not in slots:
            answer = ClassifyObject(depth, model, head=robot.head).look(cancelled)
            if answer is None:
                return None
            seen(answer, True)
            return answer.sentence(robot.language)
        # each pose of the scan is shown as it is looked at, the object found at the end
        look = ClassifyObject(depth, model, head=robot.head, on_look=lambda a: seen(a, False))
        finder = FindObject(slots["object"], look, robot.head, clock)
        answer = finder.find(cancelled)
        if answer is None:
            return None
        if answer.found:
            seen(answer, True)
        return finder.sentence(answer, robot.language)

    return run


def learn(robot: Robot, frames: Subscription, slots: Mapping[str, str]) -> Run:
    """learn person <name>: collect crops, train, store; a known name gets more images.

    The chart has asked before a known name gets here: starting means the person said yes.
    """
    people = robot.people
    name = slots.get("person", "")
    language = robot.language

    def run(cancelled: threading.Event) -> str | None:
        if people is None:
            raise DeviceError("face database", "none is open")
        if not name:
            return say(language, "ask_name")
        merge = people.knows(name)
        refused = people.refusal(name)  # a new name: one script, no look-alike of a known one
        if refused is not None:
            return say(language, "bad_name", error=refused)
        job = f"learning {name}'s face"
        progress = None
        if robot.on_job is not None:
            progress = lambda done, total: robot.on_job(job, done, total)  # noqa: E731
        activity = LearnPerson(
            name,
            people.db,
            robot.detector,
            _Unclosed(frames),
            method=people.settings.method,
            merge=merge,
            settings=people.settings.learn,
            on_progress=progress,
        )
        try:
            result = activity.run(cancelled)
        finally:
            if robot.on_job is not None:
                robot.on_job(job, 1, 1)  # ended, however it ended
        if cancelled.is_set() or not result.added:
            return None if cancelled.is_set() else say(language, "face_unclear", person=name)
        people.learned(result.recognizer)
        return say(language, "know_better" if merge else "met", person=name)

    return run


def identify(robot: Robot, frames: Subscription, slots: Mapping[str, str]) -> Run:
    """who am I: the majority answer over a few frames."""

    def run(cancelled: threading.Event) -> str | None:
        taken = []
        while len(taken) < WHO_AM_I_FRAMES and (frame := frames.next(cancelled)) is not None:
            taken.append(frame)
        if cancelled.is_set():
            return None
        recognizer = robot.people.recognizer if robot.people is not None else None
        return who_am_i(taken, robot.detector, recognizer).sentence(robot.language)

    return run


class _Unclosed:
    """The activity's frames, handed on without letting it close them: the chart does."""

    def __init__(self, frames: Subscription):
        self._frames = frames

    def next(self, cancelled: threading.Event):
        return self._frames.next(cancelled)

    def close(self) -> None:
        pass


BUILDERS: dict[str, Callable[[Robot, Subscription, Mapping[str, str]], Run]] = {
    "follow_face": follow,
    "classify_object": classify,
    "learn_person": learn,
    "who_am_i": identify,
}
