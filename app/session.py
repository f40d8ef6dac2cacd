"""One run of Eva: the devices, the state chart, the command schedule and the capture loop.

Two loops share everything else:
- simulated: the loop steps the world frame by frame and waits for the activity
  to finish each frame (lockstep), so a seed gives the same session every time;
- live: a capture thread publishes the newest frame and the loop delivers
  commands on the wall clock.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from app.capture import CaptureThread, PipelineMeter
from app.overlay import Sighting, VideoSink, annotate
from app.preload import preload_in_background
from app.recording import Recorder, truth_dict
from app.report import FollowMeter, PeopleMeter
from app.status import Person, StatusBoard, thumbnail
from app.stop_request import StopRequest
from hardware.protocols import Frame, HeadPose
from speech.command_file import TimedCommand
from speech.commands import CommandLanguage
from states.chart import EvaChart
from states.classify_object import ObjectAnswer
from states.follow_face import FollowStep
from states.head_control import GoalSender
from states.robot import Robot

log = logging.getLogger(__name__)

# After the last command, give the running activity this long before saying goodbye.
LINGER_S = 2.0
# SciPy is imported this many frames (a second at 30 Hz) into a session: not on the start's
# path (the dashboard's first frames), and before a first "follow me" usually comes.
PRELOAD_AFTER_FRAMES = 30
# An object looked at stays drawn this many frames (5 s at 30 Hz), or until the next command.
SIGHTING_FRAMES = 150


@dataclass
class SessionLog:
    """What happened, for the report: commands with their intents, preemption times."""

    commands: list[dict] = field(default_factory=list)
    preempt_ms: list[float] = field(default_factory=list)
    last_command: str = ""


class Session:
    """Wires a Robot to an EvaChart and feeds it commands until the chart ends."""

    def __init__(
        self,
        robot: Robot,
        language: CommandLanguage,
        schedule,
        video: VideoSink | None = None,
        max_s: float | None = None,
        recorder: Recorder | None = None,
        status: StatusBoard | None = None,
    ):
        """`status` is the dashboard's board: it sees every frame, step and command, and
        its typed commands arrive as if spoken (the session then ends only on goodbye)."""
        self.robot = robot
        self.recorder = recorder
        self.status = status
        self.language = language
        self.schedule = schedule
        self.video = video
        self.max_s = max_s
        self.log = SessionLog()
        self.stop = StopRequest(on_request=self._give_up_waiting)
        self._names: tuple[str, ...] | None = None  # None: not looked up yet
        self._objects: tuple[str, ...] = ()  # the object model's classes, once it is loaded
        self._listening_key: tuple | None = None
        self._listening_state = ""
        self._now: CommandLanguage = language
        self.chart: EvaChart | None = None
        self._step: FollowStep | None = None
        self._seen: tuple[ObjectAnswer, bool] | None = None  # (answer, final), from the activity
        self._seen_frames = 0  # frames it has been drawn on
        self._preload: threading.Thread | None = None
        self._frames_seen = 0
        robot.on_follow_step = self._on_follow_step
        robot.on_object_seen = self._on_object_seen
        robot.on_job = self._on_job

    def _on_follow_step(self, step: FollowStep) -> None:
        self._step = step
        if self.status is not None:
            self.status.step(step)

    def _on_job(self, job: str, done: int, total: int) -> None:
        """An activity's progress (enrollment) as a line on the dashboard, until it ends."""
        if self.status is None:
            return
        if done >= total:
            self.status.job_done(job)
        else:
            self.status.job(job, done, total)

    def _on_object_seen(self, answer: ObjectAnswer, final: bool) -> None:
        """From the classify activity's thread: the object to draw on the coming frames."""
        self._seen, self._seen_frames = (answer, final), 0

    def _sighting(self, pose: HeadPose | None) -> Sighting | None:
        """The object looked at last, drawn for the head's `pose` now (None: as it was seen)."""
        seen = self._seen
        if seen is None:
            return None
        answer, final = seen
        self._seen_frames += 1
        if self._seen_frames > SIGHTING_FRAMES or not answer.outline_deg or answer.label is None:
            return None
        turned = HeadPose(0.0, 0.0)
        if pose is not None and answer.seen_from is not None:
            turned = HeadPose(pose.pan - answer.seen_from.pan, pose.tilt - answer.seen_from.tilt)
        geometry = self.robot.geometry
        outline = np.array(
            [
                geometry.pixel_of(-right - turned.pan, -down - turned.tilt)
                for right, down in answer.outline_deg
            ]
        )
        return Sighting(outline, f"{answer.label} {round(100 * answer.probability)} %", final)

    def _preload_when_running(self) -> None:
        """Every frame: a second into the session, SciPy is imported beside it (app/preload)."""
        self._frames_seen += 1
        if self._preload is None and self._frames_seen >= PRELOAD_AFTER_FRAMES:
            self._preload = preload_in_background()

    def deliver(self, t: float, command: TimedCommand, source: str = "script") -> None:
        """Hand one command to the chart and note how fast a running activity let go."""
        self._seen = None  # a new command: the last object looked at is no longer the topic
        chart = self.chart
        intent = self._listening().parse(command.text)
        self.log.commands.append(
            {"t": round(t, 3), "text": command.text, "intent": intent.name if intent else None}
        )
        self.log.last_command = command.text
        if self.recorder is not None:
            self.recorder.command(t, command.text)
        was_busy = chart.busy
        sent = time.perf_counter()
        chart.send("command", intent=intent, text=command.text)
        if was_busy and chart.activity_returned_at is not None:
            self.log.preempt_ms.append((chart.activity_returned_at - sent) * 1000.0)
        if self.status is not None:
            self.status.heard(t, command.text, intent, reply=chart.reply, source=source)
            self.status.state(chart.state_id)

    def _language(self) -> CommandLanguage:
        """The command language with everyone enrolled so far and every known object class."""
        people = self.robot.people
        names = tuple(people.names()) if people is not None else ()
        if names != self._names:
            self._names = names
            self.language = self.language.with_slot_values("name", names)
            self._show_people()
        model = self.robot.objects.loaded() if self.robot.objects is not None else None
        classes = tuple(model.classes) if model is not None else ()
        if classes != self._objects:
            self._objects = classes
            spoken = {" ".join(w): c for w, c in self.language.slots["object"].values}
            spoken.update({c: c for c in classes if c not in spoken.values()})
            self.language = self.language.with_slot_values("object", spoken)
        return self.language

    def _listening(self) -> CommandLanguage:
        """What may be said now: `_language` cut to the intents the chart's state allows.

        A schedule that listens (`listen_for`) is told whenever that changes, so its
        recogniser's grammar is the one of this moment.
        """
        language = self._language()
        allowed = self.chart.listening_for(language.intents)
        key = (self._names, self._objects, allowed)
        if key != self._listening_key:
            self._listening_key = key
            self._now = language.restricted_to(allowed)
            listen_for = getattr(self.schedule, "listen_for", None)
            if listen_for is not None:
                listen_for(self._now)
        return self._now

    def _show_people(self) -> None:
        """The enrolled people, each with a thumbnail of a stored crop, for the dashboard."""
        people = self.robot.people
        if self.status is None or people is None:
            return
        shown = []
        for name in self._names:
            crops, _ = people.db.faces(name)
            shown.append(Person(name, thumbnail(crops[0]) if crops else None))
        self.status.set_people(shown)

    def _deliver_due(self, now: float) -> None:
        if self.chart.state_id != self._listening_state:
            self._listening_state = self.chart.state_id  # a new state may allow other words
            self._listening()
        sent = self.status.due_with_source(now) if self.status is not None else ()
        for source, (t, command) in itertools.chain(
            (("script", item) for item in self.schedule.due(now)), sent
        ):
            if self.chart.is_terminated:
                return
            self.deliver(t, command, source)
        lingered = now - self.schedule.last_t >= LINGER_S
        ran_out = self.schedule.exhausted and lingered and self.status is None
        too_long = self.max_s is not None and now >= self.max_s
        if ran_out or too_long:
            self._goodbye(now)

    def _give_up_waiting(self) -> None:
        """Ctrl-C while the start waits for the object model: the start fails at once."""
        if self.robot.objects is not None:
            self.robot.objects.give_up()

    def _take_stop_request(self, t: float) -> None:
        """Ctrl-C or SIGTERM since the last frame: goodbye, as if it had been said."""
        if self.stop.requested:
            self._goodbye(t)

    def _goodbye(self, t: float) -> None:
        """Goodbye at session time `t`, as if said, unless the chart has ended already:
        how a session ends without one (time up, Ctrl-C, the camera gone)."""
        if not self.chart.is_terminated:
            self.deliver(t, TimedCommand(None, "goodbye", 0))

    def _close_status(self) -> None:
        if self.status is not None:
            self.status.state(self.chart.state_id)
            self.status.close()

    def _record(self, frame, state: str, sighting: Sighting | None = None) -> FollowStep | None:
        self._preload_when_running()
        step = self._step if state == "follow_face" else None
        self._step = None
        if self.video is not None:
            self.video.write(
                annotate(frame.image, state, self.log.last_command, frame.t, step, sighting)
            )
        return step


class LockstepSession(Session):
    """Frame by frame, each finished before the next is captured: the simulated world, or a
    recording played back. Measures following against the truth that comes with the frames."""

    def __init__(self, robot: Robot, language, schedule, **kwargs):
        super().__init__(robot, language, schedule, **kwargs)
        self.meter = FollowMeter(robot.camera.width, robot.camera.height)
        self.people = PeopleMeter()

    def _capture(self) -> tuple[Frame, list[dict]] | None:
        """The next frame and the true faces in it; None when there are no more."""
        raise NotImplementedError

    def run(self) -> EvaChart:
        with self.stop:
            self.chart = chart = EvaChart(self.robot)
            if not chart.is_terminated:  # start failed: the devices are released already
                self._listening()  # the grammar and the dashboard know who is enrolled
            try:
                self._frames_until_the_end(chart)
            except KeyboardInterrupt:  # a second Ctrl-C or SIGTERM: end now, report and all
                self._goodbye(self.now())
        self._finish()
        if self.recorder is not None:
            self.recorder.close(self.now())
        self._close_status()
        return chart

    def _frames_until_the_end(self, chart: EvaChart) -> None:
        following = False
        while not chart.is_terminated:
            self._deliver_due(self.now())
            self._take_stop_request(self.now())
            if chart.is_terminated:
                break
            captured = self._capture()
            if captured is None:
                break
            frame, truths = captured
            if self.recorder is not None:
                frame = self.recorder.frame(frame)
            pose = self.robot.head.position()
            sighting = self._sighting(pose)
            if self.status is not None:
                self.status.frame(frame, chart.state_id, pose, sighting)
            self.robot.frames.publish(frame)
            state = chart.state_id
            step = self._record(frame, state, sighting)
            if self.recorder is not None:
                self.recorder.frame_event(frame, self.robot.head.position(), state, truths)
            if state == "follow_face":
                following = True
                self._measure(frame.t, truths)
                self.people.add(frame.t, step, truths)
            elif following:
                following = False
                self.meter.pause()
                self.people.pause()

    def now(self) -> float:
        raise NotImplementedError

    def _finish(self) -> None:
        """Whatever must happen after the last frame (a replay's trailing commands)."""

    def _measure(self, t: float, truths: list[dict]) -> None:
        people = [truth for truth in truths if not truth["is_poster"]]
        if not people:
            self.meter.add(t, None, False, False)
            return
        truth = people[0]
        center = tuple(truth["center"])
        self.meter.add(t, center, truth["in_view"], truth["in_reach"], truth["facing"])


class SimulatedSession(LockstepSession):
    """The simulated world, stepped one frame at a time: the same seed, the same session."""

    def __init__(
        self,
        robot: Robot,
        world,
        language,
        schedule,
        fps: float = 30.0,
        paced: bool = False,
        **kwargs,
    ):
        """`paced` keeps simulated time in step with the wall clock (for a person watching
        or typing); otherwise the world runs as fast as the CPU allows."""
        super().__init__(robot, language, schedule, **kwargs)
        self.world = world
        self.dt = 1.0 / fps
        self.paced = paced
        self._wall_start: float | None = None

    def now(self) -> float:
        return self.world.t

    def _capture(self) -> tuple[Frame, list[dict]]:
        world, camera = self.world, self.robot.camera
        if self.paced:
            if self._wall_start is None:
                self._wall_start = time.monotonic() - world.t
            time.sleep(max(0.0, self._wall_start + world.t + self.dt - time.monotonic()))
        world.step(self.dt)
        frame = camera.read()
        truths = world.truth(world.head.pose_exact(), camera.width, camera.height, camera.fov_deg)
        return frame, [truth_dict(truth) for truth in truths]


class LiveSession(Session):
    """Real devices: a capture thread keeps the newest frame; commands on the wall clock."""

    def __init__(self, robot: Robot, language, schedule, period_s: float = 0.0, **kwargs):
        """`period_s` paces a camera that would otherwise deliver as fast as it is read
        (a video file or an image folder) at the rate it was recorded."""
        super().__init__(robot, language, schedule, **kwargs)
        self.period_s = period_s
        self.meter = PipelineMeter()
        self._last_pose = None

    def _on_follow_step(self, step: FollowStep) -> None:
        super()._on_follow_step(step)
        self.meter.tracked(step.frame_index)
        self._last_pose = step.pose

    def run(self) -> EvaChart:
        with self.stop:
            return self._run()

    def _run(self) -> EvaChart:
        t0 = time.monotonic()
        self.chart = chart = EvaChart(self.robot)
        if not chart.is_terminated:  # start failed: the devices are released already
            self._listening()  # the grammar and the dashboard know who is enrolled
        capture = CaptureThread(self._read, self.robot.frames, self.meter, self.period_s)
        goals = GoalSender(self.robot.head)
        if not chart.is_terminated:
            goals.start()
            self.robot.goals = goals
            capture.start()
        try:
            while not chart.is_terminated:
                self._deliver_due(time.monotonic() - t0)
                self._take_stop_request(time.monotonic() - t0)
                if capture.error is not None:
                    self._goodbye(time.monotonic() - t0)
                time.sleep(0.01)
        except KeyboardInterrupt:  # a second Ctrl-C or SIGTERM: end now
            self._goodbye(time.monotonic() - t0)
        finally:
            capture.stop()
            self.robot.goals = None
            goals.stop()
            if self.recorder is not None:
                self.recorder.close(time.monotonic() - t0)
            self._close_status()
            log.info("pipeline: %s", self.meter.stats().as_dict())
        return chart

    def _read(self) -> Frame:
        """One camera frame, recorded and shown before the capture thread publishes it."""
        frame = self.robot.camera.read()
        if self.recorder is not None:
            frame = self.recorder.frame(frame)
        state = self.chart.state_id
        # No head read here: on a servo bus it is a round trip; follow steps bring the pose,
        # and an object is drawn as it was seen (the head stands still while it looks).
        sighting = self._sighting(None)
        if self.status is not None:
            self.status.frame(frame, state, sighting=sighting)
        self._record(frame, state, sighting)
        if self.recorder is not None:
            self.recorder.frame_event(frame, self._last_pose or HeadPose(0.0, 0.0), state, [])
        return frame
