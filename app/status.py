"""What the dashboard shows, as the session last reported it: a thread-safe status board.

The session writes to it from its loops (every frame, every command, every follow
step); the dashboard's request threads read it. Writes only store references and
timestamps under a lock, so they cost the tracking loop microseconds; the costly
work (drawing the overlay, JPEG encoding) happens lazily in the reader's thread,
once per new frame however many browsers watch.

Typed commands go the other way: `submit()` checks a line as the CLI checks a
command file's, and `due()` hands it to the session like a command schedule does.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from app.overlay import Sighting, annotate
from hardware.protocols import Frame, HeadPose
from speech.command_file import CommandFileProblem, TimedCommand, iter_commands
from speech.utterance import Intent, Utterance
from states.follow_face import FollowStep

# Frames over which the frame rate is averaged (about a second at 30 Hz).
FPS_WINDOW = 30
# Typed commands waiting for the session beyond this are refused, not queued for ever.
MAX_PENDING = 20
THUMBNAIL_PX = 96
# Frame rate and latency older than this are of a loop that stopped: shown as 0.
STALE_S = 2.0
# A live activity lags the camera by a frame or two; an older follow step is stale.
STEP_STALE_FRAMES = 5


@dataclass(frozen=True)
class Heard:
    """One command as the dashboard lists it: what was heard, how sure, what it meant."""

    t: float
    text: str
    confidence: float = 1.0
    alternatives: tuple[tuple[str, float], ...] = ()
    intent: str | None = None
    slots: dict[str, str] = field(default_factory=dict)
    reply: str = ""
    source: str = "speech"  # "speech", "typed" (dashboard or terminal) or "script"

    def to_json(self) -> dict:
        return {
            "t": round(self.t, 3),
            "text": self.text,
            "confidence": round(self.confidence, 3),
            "alternatives": [
                {"text": text, "confidence": round(conf, 3)} for text, conf in self.alternatives
            ],
            "intent": None if self.intent is None else {"name": self.intent, "slots": self.slots},
            "reply": self.reply,
            "source": self.source,
        }


@dataclass(frozen=True)
class Person:
    """An enrolled person: the name and a small JPEG of their face (None when there is none)."""

    name: str
    thumbnail_jpeg: bytes | None = None


@dataclass(frozen=True)
class Job:
    """A slow preparation the page shows a progress line for (the object model training)."""

    name: str
    done: int
    total: int
    what: str = ""

    def to_json(self) -> dict:
        return {"name": self.name, "done": self.done, "total": self.total, "what": self.what}


@dataclass(frozen=True)
class Snapshot:
    """Everything the dashboard shows at one moment, taken consistently under the lock."""

    state: str
    fps: float
    latency_ms: float
    head: HeadPose | None
    cpu_percent: float
    heard: tuple[Heard, ...]
    people: tuple[Person, ...]
    frame_index: int
    jobs: tuple[Job, ...] = ()
    seen: Sighting | None = None  # the object drawn on the latest frame

    def status_json(self) -> dict:
        """The /api/status document, exactly the keys issue 7 names."""
        head = self.head or HeadPose(0.0, 0.0)
        return {
            "state": self.state,
            "fps": round(self.fps, 2),
            "latency_ms": round(self.latency_ms, 2),
            "head": {"pan": round(head.pan, 2), "tilt": round(head.tilt, 2)},
            "last_utterance": self.heard[-1].to_json() if self.heard else None,
            "people": [p.name for p in self.people],
        }


def thumbnail(image: np.ndarray, size: int = THUMBNAIL_PX) -> bytes:
    """A square JPEG of a face image (grey or BGR), for `Person.thumbnail_jpeg`."""
    if image.ndim not in (2, 3) or image.size == 0:
        raise ValueError(f"thumbnail: expected a grey or BGR image, got shape {image.shape}")
    small = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 85])
    if not ok:
        raise ValueError("thumbnail: the image could not be encoded as JPEG")
    return data.tobytes()


class StatusBoard:
    """The session's latest state, frame and words, for readers in other threads."""

    def __init__(self, history: int = 10, jpeg_quality: int = 85):
        self.jpeg_quality = jpeg_quality
        self._cond = threading.Condition()
        self._state = "start"
        self._frame: Frame | None = None
        self._frame_state = "start"
        self._head: HeadPose | None = None
        self._latency = (0.0, 0.0)  # (when measured, ms)
        self._arrivals: deque[tuple[int, float]] = deque(maxlen=FPS_WINDOW)  # (index, time)
        self._step: FollowStep | None = None
        self._sighting: Sighting | None = None
        self._heard: deque[Heard] = deque(maxlen=history)
        self._people: tuple[Person, ...] = ()
        self._jobs: dict[str, Job] = {}
        self._jpeg: tuple[int, bytes] | None = None
        self._encode_lock = threading.Lock()
        self._cpu_mark = (time.perf_counter(), time.process_time())
        self._cpu_percent = 0.0
        self._typed: queue.Queue[str] = queue.Queue(maxsize=MAX_PENDING)
        self.closed = False

    # -- written by the session ------------------------------------------------------

    def frame(
        self,
        frame: Frame,
        state: str,
        head: HeadPose | None = None,
        sighting: Sighting | None = None,
    ) -> None:
        """Every frame, as it is captured (before the activity gets it): the frame, the chart's
        state, the head's pose when reading it is cheap (a follow step brings it too), and
        the object looked at, as this frame shows it."""
        now = time.perf_counter()
        with self._cond:
            self._frame = frame
            self._sighting = sighting
            self._frame_state = self._state = state
            if head is not None:
                self._head = head
            self._arrivals.append((frame.index, now))
            self._cond.notify_all()

    def step(self, step: FollowStep) -> None:
        """Every frame the follow activity finished: the overlay's detections and track, the
        head's pose, and the latency from the frame's capture to this decision."""
        now = time.perf_counter()
        with self._cond:
            self._step = step
            self._head = step.pose
            for index, arrived in reversed(self._arrivals):
                if index == step.frame_index:
                    self._latency = (now, 1000.0 * (now - arrived))
                    break

    def state(self, state: str) -> None:
        """On a state change between frames (the chart's state id)."""
        with self._cond:
            self._state = state

    def heard(
        self,
        t: float,
        text: str,
        intent: Intent | None,
        utterance: Utterance | None = None,
        reply: str = "",
        source: str = "speech",
    ) -> None:
        """On every command delivered: the words, the recogniser's hypotheses, the intent."""
        entry = Heard(
            t=t,
            text=text,
            confidence=utterance.confidence if utterance else 1.0,
            alternatives=utterance.alternatives if utterance else (),
            intent=intent.name if intent else None,
            slots=dict(intent.slots) if intent else {},
            reply=reply,
            source=source,
        )
        with self._cond:
            self._heard.append(entry)

    def set_people(self, people: Iterable[Person]) -> None:
        """When the enrolled people change (at start and after an enrollment)."""
        people = tuple(people)
        with self._cond:
            self._people = people

    def job(self, name: str, done: int, total: int, what: str = "") -> None:
        """A slow preparation's progress (from its own thread); `job_done` removes it."""
        with self._cond:
            self._jobs[name] = Job(name, done, total, what)

    def job_done(self, name: str) -> None:
        with self._cond:
            self._jobs.pop(name, None)

    def close(self) -> None:
        """The session ended: wake and release every reader waiting for a frame."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    # -- typed commands, from the dashboard to the session -------------------------------

    def submit(self, text: str, source: str = "typed") -> str:
        """Queue a command for the session; the cleaned text, or ValueError saying why.
        `source` is who sent it ("typed" on the dashboard, "ros"), as reports show it."""
        if not isinstance(text, str):
            raise ValueError("command: expected text")
        items = list(iter_commands([text], "command"))
        for item in items:
            if isinstance(item, CommandFileProblem):
                # "command:1: what" -> "command: what"; a typed command has no lines.
                raise ValueError("command: " + item.message.split(": ", 1)[-1])
        if not items:
            raise ValueError("command: empty (type a command such as 'follow me')")
        if self.closed:
            raise ValueError("command: the session has ended")
        cleaned = items[0].text
        try:
            self._typed.put_nowait((cleaned, source))
        except queue.Full:
            raise ValueError(
                f"command: {MAX_PENDING} commands are already waiting; try again shortly"
            ) from None
        return cleaned

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        """The commands waiting, as a schedule's `due` gives them: (now, command)."""
        for _, item in self.due_with_source(now):
            yield item

    def due_with_source(self, now: float) -> Iterator[tuple[str, tuple[float, TimedCommand]]]:
        """The commands waiting and who sent each: (source, (now, command))."""
        while True:
            try:
                text, source = self._typed.get_nowait()
            except queue.Empty:
                return
            yield source, (now, TimedCommand(now, text, 0))

    # -- read by the dashboard -----------------------------------------------------------

    def snapshot(self) -> Snapshot:
        with self._cond:
            arrivals = tuple(t for _, t in self._arrivals)
            frame = self._frame
            measured_at, latency_ms = self._latency
            snap = Snapshot(
                state=self._state,
                fps=_rate(arrivals),
                # No activity has decided anything lately: nothing is waiting, no latency.
                latency_ms=latency_ms if time.perf_counter() - measured_at < STALE_S else 0.0,
                head=self._head,
                cpu_percent=self._cpu(),
                heard=tuple(self._heard),
                people=self._people,
                frame_index=frame.index if frame is not None else -1,
                jobs=tuple(self._jobs.values()),
                seen=self._sighting,
            )
        return snap

    def _cpu(self) -> float:
        """Process CPU time over wall time since the last reading, in % of one core."""
        wall, cpu = time.perf_counter(), time.process_time()
        last_wall, last_cpu = self._cpu_mark
        if wall - last_wall >= 0.5:
            self._cpu_percent = 100.0 * (cpu - last_cpu) / (wall - last_wall)
            self._cpu_mark = (wall, cpu)
        return self._cpu_percent

    def wait_jpeg(self, after_index: int, timeout: float) -> tuple[int, bytes] | None:
        """The annotated JPEG of the first frame newer than `after_index`, or None on timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self.closed and (self._frame is None or self._frame.index <= after_index):
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            if self._frame is None:
                return None
        return self.jpeg()

    def jpeg(self) -> tuple[int, bytes] | None:
        """(frame index, annotated JPEG) of the latest frame; encoded once per frame."""
        with self._encode_lock:
            with self._cond:
                frame, state, step = self._frame, self._frame_state, self._step
                sighting = self._sighting
                last = self._heard[-1].text if self._heard else ""
                cached = self._jpeg
            if frame is None:
                return None
            if cached is not None and cached[0] == frame.index:
                return cached
            # Only a follow step of this frame (or, live, of the last few) belongs on it.
            if step is not None and (
                state != "follow_face"
                or not 0 <= frame.index - step.frame_index < STEP_STALE_FRAMES
            ):
                step = None
            image = annotate(frame.image, state, last, frame.t, step, sighting)
            ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if not ok:
                return None
            self._jpeg = (frame.index, data.tobytes())
            return self._jpeg

    def thumbnail_of(self, index: int) -> bytes | None:
        with self._cond:
            people = self._people
        if 0 <= index < len(people):
            return people[index].thumbnail_jpeg
        return None


def _rate(arrivals: tuple[float, ...]) -> float:
    """Frames per second over the window; 0 until two frames, or when the loop stalled."""
    if len(arrivals) < 2:
        return 0.0
    span = arrivals[-1] - arrivals[0]
    if span <= 0 or time.perf_counter() - arrivals[-1] > STALE_S:
        return 0.0
    return (len(arrivals) - 1) / span
