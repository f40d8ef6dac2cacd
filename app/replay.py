"""`eva replay`: perception and the state machine re-run on a recording, frame by frame.

The recorded frames play the camera, the recorded head poses the head and the recorded
depth captures the depth camera, so a simulated session replays to the same states,
commands, answers and follow figures.
"""

from __future__ import annotations

from pathlib import Path

from app.config import Config, apply
from app.devices import build_detector, build_follow_settings, session_language
from app.object_models import load_object_model
from app.paths import data_dir
from app.recording import Recording, read_recording
from app.session import LockstepSession
from hardware.depth_protocol import DepthFrame
from hardware.frame_feed import FrameFeed
from hardware.protocols import DeviceError, Frame, HeadPose, JointLimits
from hardware.speaker import TranscriptSpeaker
from speech.command_file import TimedCommand
from speech.commands import CommandLanguage
from states.background_model import BackgroundModel
from states.robot import Robot


class ReplayCamera:
    """The recorded frames, in order."""

    name = "recorded camera"

    def __init__(self, recording: Recording):
        self.recording = recording
        camera = recording.header["camera"]
        self.width, self.height = camera["width"], camera["height"]
        self.fov_deg = tuple(camera["fov_deg"])
        self.position = 0

    def open(self) -> None:
        if not self.recording.frames:
            raise DeviceError(self.name, f"{self.recording.folder} holds no frames")

    def read(self) -> Frame:
        """The first recorded frame (start's check); the session itself uses `frame()`."""
        return self.frame(0)

    def frame(self, position: int) -> Frame:
        event = self.recording.frames[position]
        return Frame(event.t, self.recording.image(event.index), event.index)

    def close(self) -> None:
        pass


class ReplayDepthCamera:
    """The recorded depth captures, in the order the live session read them."""

    name = "recorded depth camera"

    def __init__(self, recording: Recording):
        self.recording = recording
        self.read_so_far = 0

    def open(self) -> None:
        pass

    def read(self) -> DepthFrame:
        if self.read_so_far >= len(self.recording.depth_times):
            raise DeviceError(self.name, "the recording holds no more captures")
        frame = self.recording.depth(self.read_so_far)
        self.read_so_far += 1
        return frame

    def close(self) -> None:
        pass


class ReplayHead:
    """Reports the recorded pose of the frame being replayed; keeps the goals it is sent."""

    name = "recorded head"

    def __init__(self, limits: JointLimits, first: HeadPose):
        self.limits = limits
        self.pose = first
        self.goals: list[HeadPose] = []

    def open(self) -> None:
        pass

    def move_to(self, goal: HeadPose) -> None:
        self.goals.append(self.limits.clamp(goal))

    def position(self) -> HeadPose:
        return self.pose

    def set_torque(self, on: bool) -> None:
        pass

    def close(self) -> None:
        pass


class NoWaitClock:
    """Replays do not wait: a recorded head never moves, so parking gives up at once."""

    def __init__(self):
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


class ReplaySession(LockstepSession):
    """Plays a recording's frames and commands into a fresh chart."""

    def __init__(self, robot: Robot, recording: Recording, language: CommandLanguage, **kwargs):
        super().__init__(robot, language, schedule=None, **kwargs)
        self.recording = recording
        self._items = list(recording.frames_with_commands())
        self._position = 0

    def now(self) -> float:
        if self._position < len(self.recording.frames):
            return self.recording.frames[self._position].t
        return self.recording.end_t

    def _deliver_due(self, now: float) -> None:
        if self._position < len(self._items):
            for command in self._items[self._position][0]:
                if not self.chart.is_terminated:
                    self.deliver(command.t, TimedCommand(command.t, command.text, 0))

    def _capture(self):
        if self._position >= len(self.recording.frames):
            return None
        event = self.recording.frames[self._position]
        frame = self.robot.camera.frame(self._position)
        self.robot.head.pose = event.pose
        self._position += 1
        return frame, list(event.truth)

    def _finish(self) -> None:
        self._deliver_due(self.now())  # the commands after the last frame (e.g. goodbye)


def replay(folder: str | Path, data: str | Path | None = None) -> ReplaySession:
    """Replay the recording in `folder`; the finished session (its chart, log and meter).

    Recorded depth captures play the depth camera; "what is this" is answered again by the
    object model in the data directory `data` (default: app.paths.data_dir()).
    """
    recording = read_recording(folder)
    config = apply(Config(), recording.header["config"], f"{folder}/session.json")
    first = recording.frames[0].pose if recording.frames else HeadPose(0.0, 0.0)
    h = config.head
    robot = Robot(
        camera=ReplayCamera(recording),
        head=ReplayHead(JointLimits(h.pan_min, h.pan_max, h.tilt_min, h.tilt_max), first),
        speaker=TranscriptSpeaker(stream=_Silent()),
        frames=FrameFeed(lockstep=True),
        detector=build_detector(config),
        follow=build_follow_settings(config),
        clock=NoWaitClock(),
    )
    robot.language = config.speech.language
    if recording.depth_times:
        robot.depth = ReplayDepthCamera(recording)
        robot.objects = BackgroundModel(  # waited for at start: a replay answers the same
            lambda progress: load_object_model(config.objects.model, data_dir(data), progress)
        )
    session = ReplaySession(robot, recording, session_language(config))
    session.run()
    return session


class _Silent:
    """A text stream that drops what is written: a replay does not speak again."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass
