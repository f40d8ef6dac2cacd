"""The live ROS 2 interface: publishes what the session reports, takes commands and goals.

`RosBoard` is the session's StatusBoard (the dashboard may read the same one) that also
wakes the interface's thread on every frame, state change and command heard. That
thread does the costly part (JPEG, serialising, writing), so the session's loops pay
microseconds, as for the dashboard. A command on `<ns>/command` goes through
`StatusBoard.submit`, the dashboard's line checks, and reaches the chart as a typed one
does (preempting what runs); a head goal is checked here and honoured in main only.
Whatever is refused is logged and answered on `<ns>/refused`, and the session goes on.
"""

from __future__ import annotations

import logging
import math
import queue
import sys
import threading
import time

import cv2

from app.ros import RosError, require_dds
from app.ros.network import dds_topic, domain_id, ros_qos, use_loopback_unless_configured
from app.ros.topics import (
    CAMERA_FRAME,
    JOINTS,
    PUBLISHED,
    SUBSCRIBED,
    faces_document,
    state_document,
    to_json,
    topic_names,
)
from app.status import Heard, StatusBoard
from hardware.protocols import HeadPose

log = logging.getLogger(__name__)

# The state and the people are sent on change and again this often, for peers that join.
REPEAT_S = 1.0
DIAGNOSTICS_S = 1.0
RAW_JPEG_QUALITY = 80
# A refusal is a fault on /diagnostics for this long.
FAULT_S = 10.0


class RosBoard(StatusBoard):
    """A StatusBoard that tells the ROS interface when there is something new to send."""

    def __init__(self):
        super().__init__()
        self.changed = threading.Event()
        self._heard_new: queue.SimpleQueue[Heard] = queue.SimpleQueue()

    def frame(self, frame, state, head=None, sighting=None) -> None:
        super().frame(frame, state, head, sighting)
        self.changed.set()

    def step(self, step) -> None:
        super().step(step)
        self.changed.set()

    def state(self, state: str) -> None:
        super().state(state)
        self.changed.set()

    def heard(self, *args, **kwargs) -> None:
        super().heard(*args, **kwargs)
        with self._cond:
            self._heard_new.put(self._heard[-1])
        self.changed.set()

    def close(self) -> None:
        super().close()
        self.changed.set()

    def latest(self):
        """(the newest frame, the newest follow step), either None when there is none."""
        with self._cond:
            return self._frame, self._step

    def new_heard(self) -> list[Heard]:
        items = []
        while True:
            try:
                items.append(self._heard_new.get_nowait())
            except queue.Empty:
                return items


class RosInterface:
    """One DDS participant on the ROS 2 domain, Eva's topics, and the thread sending them."""

    def __init__(self, settings, board: RosBoard, robot=None):
        """`settings` is the configuration's [ros] section; `robot` (states.robot.Robot)
        takes head goals, None refuses them."""
        require_dds()
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
        from cyclonedds.core import Listener
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        from app.ros import messages

        self.settings = settings
        self.board = board
        self.robot = robot
        self.names = topic_names(settings.namespace)  # ValueError for a bad namespace
        self.loopback = use_loopback_unless_configured()
        self.domain = domain_id(settings.domain_id)
        self.counts = {key: 0 for key in PUBLISHED}
        self.refusals: list[tuple[float, str]] = []  # (time, reason)
        self._m = messages
        types = {ros: cls for cls, ros in messages.ROS_TYPES.items()}
        qos = ros_qos()
        try:
            self._participant = participant = DomainParticipant(self.domain)
        except Exception as err:  # the DDS library's own error, e.g. a bad CYCLONEDDS_URI
            raise RosError(
                f"ROS 2 interface: DDS cannot start on domain {self.domain}: {err}"
            ) from None

        def topic(key, spec):
            return Topic(participant, dds_topic(self.names[key]), types[spec.ros_type], qos=qos)

        self._writers = {
            key: DataWriter(participant, topic(key, spec), qos=qos)
            for key, spec in PUBLISHED.items()
        }
        handlers = {"command": self._on_command, "head_goal": self._on_head_goal}
        self._readers = [
            DataReader(
                participant,
                topic(key, spec),
                qos=qos,
                listener=Listener(on_data_available=handlers[key]),
            )
            for key, spec in SUBSCRIBED.items()
        ]
        self._publications = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
        self._warned: set[str] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ros", daemon=True)
        self._sent = {"frame": -1, "step": -1, "state": "", "people": None}
        self._at = {"state": 0.0, "people": 0.0, "diagnostics": 0.0, "camera": 0.0}
        self._last_joint: tuple[float, HeadPose] | None = None  # (frame time, pose)

    @property
    def where(self) -> str:
        network = "loopback only" if self.loopback else "CYCLONEDDS_URI"
        return f"domain {self.domain}, {self.names['state'].rsplit('/', 1)[0] or '/'}, {network}"

    def start(self) -> RosInterface:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Send what is left (the final state), then leave the domain."""
        self._stop.set()
        self.board.changed.set()
        self._thread.join(timeout=5.0)
        self._publish(time.time())
        # Deleting the participant deletes its writers, each lingering until its samples
        # are acknowledged (Cyclone's WriterLingerDuration), so the last state arrives.
        self._participant.__del__()

    # -- sending -------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            self.board.changed.wait(0.5)
            self.board.changed.clear()
            if self._stop.is_set():
                return
            try:
                self._publish(time.time())
            except Exception:  # a peer's trouble must never end the session
                log.exception("ros: sending failed")

    def _write(self, key: str, message) -> None:
        self._writers[key].write(message)
        self.counts[key] += 1

    def _string(self, key: str, document: dict) -> None:
        self._write(key, self._m.String(to_json(document)))

    def _publish(self, now: float) -> None:
        m, board, sent, at = self._m, self.board, self._sent, self._at
        snap = board.snapshot()
        frame, step = board.latest()
        if frame is not None and frame.index != sent["frame"]:
            sent["frame"] = frame.index
            if snap.head is not None:
                self._write("joint_states", self._joint_state(now, frame.t, snap.head))
            self._camera(now, frame)
        if step is not None and step.frame_index != sent["step"]:
            sent["step"] = step.frame_index
            self._string("faces", faces_document(step))
        if snap.state != sent["state"] or now - at["state"] >= REPEAT_S:
            sent["state"], at["state"] = snap.state, now
            self._string("state", state_document(snap.state, frame.t if frame else 0.0))
        people = [p.name for p in snap.people]
        if people != sent["people"] or now - at["people"] >= REPEAT_S:
            sent["people"], at["people"] = people, now
            self._string("people", {"people": people})
        for heard in board.new_heard():
            self._string("heard", heard.to_json())
        if now - at["diagnostics"] >= DIAGNOSTICS_S:
            at["diagnostics"] = now
            self._write("diagnostics", m.diagnostics(now, self._statuses(now, snap)))
            self._check_peers()

    def _joint_state(self, now: float, t: float, pose: HeadPose):
        """Pan and tilt with their speeds, from the pose's change since the last frame."""
        speed = [0.0, 0.0]
        if self._last_joint is not None:
            last_t, last = self._last_joint
            if t > last_t:
                dt = t - last_t
                speed = [(pose.pan - last.pan) / dt, (pose.tilt - last.tilt) / dt]
        self._last_joint = (t, pose)
        return self._m.joint_state(now, list(JOINTS), [pose.pan, pose.tilt], speed)

    def _camera(self, now: float, frame) -> None:
        mode, hz = self.settings.camera, self.settings.camera_hz
        if mode == "off" or now - self._at["camera"] < 1.0 / hz:
            return
        if mode == "annotated":
            encoded = self.board.jpeg()
            data = encoded[1] if encoded is not None else None
        else:
            quality = [cv2.IMWRITE_JPEG_QUALITY, RAW_JPEG_QUALITY]
            ok, jpeg = cv2.imencode(".jpg", frame.image, quality)
            data = jpeg.tobytes() if ok else None
        if data is not None:
            self._at["camera"] = now
            self._write("camera", self._m.jpeg_image(now, CAMERA_FRAME, data))

    def _statuses(self, now: float, snap) -> list:
        m = self._m
        prefix = self.names["state"].strip("/").rsplit("/", 1)[0].replace("/", "_") or "eva"
        head = snap.head or HeadPose(0.0, 0.0)
        last = snap.heard[-1] if snap.heard else None
        recent = [reason for t, reason in self.refusals if now - t < FAULT_S]
        return [
            m.status(
                m.OK if snap.fps > 0 else m.WARN,
                f"{prefix}: camera",
                f"{snap.fps:.1f} frames/s" if snap.fps > 0 else "no frames",
                {"fps": f"{snap.fps:.2f}", "frame": snap.frame_index},
            ),
            m.status(
                m.OK,
                f"{prefix}: head",
                f"pan {head.pan:.1f} deg, tilt {head.tilt:.1f} deg",
                {"pan_deg": f"{head.pan:.2f}", "tilt_deg": f"{head.tilt:.2f}"},
            ),
            m.status(
                m.OK,
                f"{prefix}: speech",
                f'last heard "{last.text}"' if last else "nothing heard yet",
                {"intent": (last.intent or "") if last else "", "state": snap.state},
            ),
            m.status(
                m.WARN if recent else m.OK,
                f"{prefix}: faults",
                recent[-1] if recent else "none",
                {"refused": len(self.refusals)},
            ),
        ]

    def _check_peers(self) -> None:
        """Warn once about another writer on Eva's own topics (a second Eva in the same
        namespace) and about a topic of Eva's written with another type."""
        mine = self._participant.guid
        specs = {**PUBLISHED, **SUBSCRIBED}
        expected = {dds_topic(self.names[k]): spec.ros_type for k, spec in specs.items()}
        dds_types = {ros: cls.__idl_typename__ for cls, ros in self._m.ROS_TYPES.items()}
        ours = {dds_topic(self.names[k]) for k in PUBLISHED if k != "diagnostics"}
        for sample in self._publications.take(N=200):
            name = sample.topic_name
            if name not in expected or sample.participant_key == mine:
                continue
            if sample.type_name != dds_types[expected[name]]:
                self._warn_once(
                    f"{name}:{sample.type_name}",
                    f"ros: a peer writes {name[2:]} as {sample.type_name}; Eva uses "
                    f"{expected[name]} there and will not see it",
                )
            elif name in ours:
                self._warn_once(
                    name,
                    f"ros: another participant publishes {name[2:]} on domain {self.domain} "
                    "(a second Eva?); give each Eva its own ros.namespace",
                )

    def _warn_once(self, key: str, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.debug("%s", message)  # said on stderr below, once
            print(f"eva: {message[len('ros: ') :]}", file=sys.stderr, flush=True)

    # -- receiving (in Cyclone's listener thread) -------------------------------------

    def _refuse(self, key: str, given: str, reason: str) -> None:
        log.warning("ros: %s refused: %s", self.names[key], reason)
        self.refusals.append((time.time(), reason))
        self._string("refused", {"topic": self.names[key], "input": given, "reason": reason})

    def _on_command(self, reader) -> None:
        # Not a String: the note that a writer has gone (cyclonedds' InvalidSample).
        for sample in (s for s in reader.take(N=20) if isinstance(s, self._m.String)):
            try:
                self.board.submit(sample.data, source="ros")
            except ValueError as err:
                self._refuse("command", sample.data, str(err))

    def _on_head_goal(self, reader) -> None:
        for sample in (s for s in reader.take(N=20) if isinstance(s, self._m.JointState)):
            given = to_json(
                {"name": list(sample.name), "position": [_json_number(p) for p in sample.position]}
            )
            goal, reason = self._head_goal(sample)
            if goal is None:
                self._refuse("head_goal", given, reason)
                continue
            try:
                if self.robot.goals is not None:
                    self.robot.goals.submit(goal)
                else:
                    self.robot.head.move_to(goal)
            except Exception as err:  # the head's own error: said, never fatal
                self._refuse("head_goal", given, f"the head did not take it: {err}")

    def _head_goal(self, sample) -> tuple[HeadPose | None, str]:
        """The pose asked for (joints not named keep theirs), or None and the reason."""
        if self.robot is None:
            return None, "this Eva has no head to move"
        names, positions = list(sample.name), list(sample.position)
        if not names or len(names) != len(positions):
            return None, (
                f"head goal: give each joint's name with its position "
                f"({len(names)} names, {len(positions)} positions)"
            )
        unknown = [n for n in names if n not in JOINTS]
        if unknown or len(set(names)) != len(names):
            return None, f"head goal: joints are {', '.join(JOINTS)}, each once; got {names}"
        if not all(math.isfinite(p) for p in positions):
            return None, "head goal: positions must be finite numbers (radians)"
        state = self.board.snapshot().state
        if state != "main":
            return None, f"head goal: taken only in main, and Eva is in {state}"
        pose = self.board.snapshot().head or HeadPose(0.0, 0.0)
        wanted = {"pan": pose.pan, "tilt": pose.tilt}
        wanted.update({n: math.degrees(p) for n, p in zip(names, positions, strict=True)})
        goal = HeadPose(wanted["pan"], wanted["tilt"])
        limits = self.robot.head.limits
        if not limits.contains(goal):
            return None, (
                f"head goal: pan {goal.pan:.1f} deg, tilt {goal.tilt:.1f} deg is out of reach "
                f"(pan {limits.pan_min:g}..{limits.pan_max:g}, tilt {limits.tilt_min:g}.."
                f"{limits.tilt_max:g} deg)"
            )
        return goal, ""


def _json_number(value: float) -> float | str:
    return value if math.isfinite(value) else str(value)
