"""Session recordings: every frame, head pose, command and (simulated) truth, for replay.

A recording is a folder:
    session.json    format version, configuration, camera geometry, frame rate
    frames/NNNNNN.jpg
    depth/NNNNNN.npz  each depth capture (points, colours), in the order they were read
    events.jsonl    one JSON object a line: frames (time, pose, truth), depth captures and
                    commands

Perception runs on the frame as stored (JPEG-decoded), not on the camera's raw
frame, so a replay sees exactly the pixels the live run saw. A recording holds video of
people, so its folders are 0700 and its files 0600, like the data directory.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from app.paths import create_private, private_dir
from hardware.depth_protocol import DepthCamera, DepthFrame
from hardware.image_files import ImageFileError, read_image
from hardware.protocols import Frame, HeadPose

FORMAT = "eva-recording"
VERSION = 1
JPEG_QUALITY = 92


class RecordingError(ValueError):
    """A recording folder that cannot be replayed; the message says what is wrong."""


@dataclass(frozen=True)
class FrameEvent:
    index: int
    t: float
    pose: HeadPose
    state: str
    truth: tuple[dict, ...]  # simulated faces: app/recording.truth_dict's keys


@dataclass(frozen=True)
class CommandEvent:
    t: float
    text: str
    before_frame: int  # delivered just before this frame index was captured


class Recorder:
    """Writes a recording while a session runs."""

    def __init__(self, folder: str | Path, config: dict, geometry: dict, fps: float):
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise RecordingError(f"recording folder {self.folder} is not empty")
        private_dir(self.folder)
        private_dir(self.folder / "frames")
        header = {
            "format": FORMAT,
            "version": VERSION,
            "config": config,
            "camera": geometry,
            "fps": fps,
        }
        with create_private(self.folder / "session.json", text=True) as file:
            file.write(json.dumps(header, indent=2) + "\n")
        self._events = create_private(self.folder / "events.jsonl", text=True)
        self.next_index = 0
        self.depth_count = 0

    def frame(self, frame: Frame) -> Frame:
        """Store the frame; returns it as stored, for perception to use."""
        ok, jpeg = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise OSError(f"cannot encode frame {frame.index} for the recording")
        with create_private(self.folder / "frames" / f"{frame.index:06d}.jpg") as file:
            file.write(jpeg.tobytes())
        self.next_index = frame.index + 1
        stored = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
        return Frame(t=frame.t, image=stored, index=frame.index)

    def frame_event(self, frame: Frame, pose: HeadPose, state: str, truth: list) -> None:
        self._write(
            {
                "kind": "frame",
                "index": frame.index,
                "t": frame.t,
                "pose": [pose.pan, pose.tilt],
                "state": state,
                "truth": truth,
            }
        )

    def depth(self, frame: DepthFrame) -> None:
        """Store a depth capture (uncompressed: saving must not slow a live "what is this")."""
        number = self.depth_count
        folder = private_dir(self.folder / "depth")
        arrays = {"points": frame.points}
        if frame.colors is not None:
            arrays["colors"] = frame.colors
        with create_private(folder / f"{number:06d}.npz") as file:
            np.savez(file, **arrays)
        self.depth_count += 1
        self._write({"kind": "depth", "number": number, "t": frame.t, "index": frame.index})

    def command(self, t: float, text: str) -> None:
        self._write({"kind": "command", "t": t, "text": text, "before_frame": self.next_index})

    def close(self, t: float) -> None:
        self._write({"kind": "end", "t": t})
        self._events.close()

    def _write(self, event: dict) -> None:
        self._events.write(json.dumps(event) + "\n")
        self._events.flush()


class RecordingDepthCamera:
    """A depth camera whose every capture also goes into the recording."""

    def __init__(self, camera: DepthCamera, recorder: Recorder):
        self.camera = camera
        self.recorder = recorder
        self.name = camera.name

    def open(self) -> None:
        self.camera.open()

    def read(self) -> DepthFrame:
        frame = self.camera.read()
        self.recorder.depth(frame)
        return frame

    def close(self) -> None:
        self.camera.close()


def truth_dict(truth) -> dict:
    """A simulated face's truth as plain JSON data (what the meter and recordings use)."""
    data = dataclasses.asdict(truth)
    return {
        "name": data["name"],
        "center": list(data["center"]),
        "in_view": bool(data["in_view"]),
        "in_reach": bool(data["in_reach"]),
        "is_poster": bool(data.get("is_poster", False)),
        "box": [float(x) for x in data["box"]],
        "facing": bool(data.get("facing", True)),
    }


@dataclass
class Recording:
    """A recording read back: its header, frame events and command events."""

    folder: Path
    header: dict
    frames: list[FrameEvent]
    commands: list[CommandEvent]
    end_t: float
    depth_times: list[tuple[float, int]] = dataclasses.field(default_factory=list)  # (t, index)

    def image(self, index: int) -> np.ndarray:
        path = self.folder / "frames" / f"{index:06d}.jpg"
        try:
            return read_image(path, cv2.IMREAD_COLOR)
        except ImageFileError as err:
            raise RecordingError(f"recording {self.folder}: frame {err}") from None

    def depth(self, number: int) -> DepthFrame:
        """The `number`-th depth capture, as it was read."""
        path = self.folder / "depth" / f"{number:06d}.npz"
        t, index = self.depth_times[number]
        try:
            with np.load(path) as arrays:
                colors = arrays["colors"] if "colors" in arrays else None
                return DepthFrame(t, arrays["points"], colors, index)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            raise RecordingError(f"recording {self.folder}: {path.name} is missing or bad") from err

    def frames_with_commands(self) -> Iterator[tuple[list[CommandEvent], FrameEvent | None]]:
        """Each frame with the commands delivered just before it; trailing commands last."""
        pending = list(self.commands)
        for event in self.frames:
            due = [c for c in pending if c.before_frame <= event.index]
            pending = pending[len(due) :]
            yield due, event
        if pending:
            yield pending, None


def read_recording(folder: str | Path) -> Recording:
    """Read and check a recording folder; RecordingError says what is wrong with it."""
    folder = Path(folder)
    header_path = folder / "session.json"
    if not header_path.is_file():
        raise RecordingError(f"{folder} is no recording: session.json is missing")
    try:
        header = json.loads(header_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RecordingError(f"{header_path}: cannot be read ({err})") from None
    if not isinstance(header, dict):
        raise RecordingError(f"{header_path}: is no JSON object")
    if header.get("format") != FORMAT:
        raise RecordingError(f"{folder} is no Eva recording (format {header.get('format')!r})")
    if header.get("version") != VERSION:
        raise RecordingError(
            f"{folder} was recorded by format version {header.get('version')}; "
            f"this Eva replays version {VERSION}"
        )
    for key in ("camera", "config"):
        if not isinstance(header.get(key), dict):
            raise RecordingError(f"{header_path}: {key!r} is missing or not an object")
    frames, commands, depth_times, end_t = [], [], [], None
    events_path = folder / "events.jsonl"
    if not events_path.is_file():
        raise RecordingError(f"recording {folder}: events.jsonl is missing")
    for number, line in enumerate(events_path.read_text(encoding="utf-8").splitlines(), 1):
        try:
            event = json.loads(line)
            kind = event["kind"]
            if kind == "frame":
                frames.append(
                    FrameEvent(
                        _whole(event["index"]),
                        _finite(event["t"]),
                        HeadPose(*map(_finite, event["pose"])),
                        str(event["state"]),
                        tuple(event["truth"]),
                    )
                )
            elif kind == "command":
                if not isinstance(event["text"], str):
                    raise ValueError(f"a command's text is {event['text']!r}, not words")
                commands.append(
                    CommandEvent(_finite(event["t"]), event["text"], _whole(event["before_frame"]))
                )
            elif kind == "depth":
                if _whole(event["number"]) != len(depth_times):
                    raise ValueError(f"depth capture {event['number']} out of order")
                depth_times.append((_finite(event["t"]), _whole(event["index"])))
            elif kind == "end":
                end_t = _finite(event["t"])
        except (json.JSONDecodeError, KeyError, TypeError, ValueError, OverflowError) as err:
            raise RecordingError(f"{events_path}:{number}: bad event ({err})") from None
    if end_t is None:
        raise RecordingError(
            f"recording {folder} is incomplete (the session did not end; was it killed?)"
        )
    return Recording(folder, header, frames, commands, end_t, depth_times)


def _finite(value) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{value!r} is not a finite number")
    return number


def _whole(value) -> int:
    """A frame index or count as written: an int, not a string or a float."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{value!r} is not a frame number")
    return value
