"""The ROS 2 interface as a load beside the follow loop, and how fast its messages arrive.

`RosTraffic` runs a live `RosInterface` in the benchmark's process and feeds its board at
30 Hz as a session does (a frame of the simulated room, the head's pose, a follow step
with a face), so it encodes, serialises and writes what a session's would. A second
process (`python -m app.ros.load DOMAIN SECONDS`) subscribes to the joint states over
loopback and reports, from their header stamps, how long each took to arrive (one
machine, one clock). `eva bench pipeline --ros` runs it alongside the 30 Hz loop.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
import threading
import time

import numpy as np

FPS = 30.0
STARTUP_S = 4.0  # for the listener to start and find Eva before the measurement


class RosTraffic:
    """Feeds a RosInterface like a 30 Hz session until told to stop; the figures.

    The interface, the listening process and the frame are made here, before the
    measurement, as a session has them before it follows anyone."""

    def __init__(self, settings=None):
        from app.config import RosConfig
        from app.ros.network import use_loopback_unless_configured
        from app.ros.node import RosBoard, RosInterface

        use_loopback_unless_configured()  # the listener inherits it
        settings = settings or RosConfig(domain_id=random.randint(100, 200))
        self.image, self.step = _room_frame()
        self.board = RosBoard()
        self.ros = RosInterface(settings, self.board).start()
        self._left = False
        try:
            self.listener = subprocess.Popen(
                [sys.executable, "-m", "app.ros.load", str(self.ros.domain), "86400"],
                stdout=subprocess.PIPE,
                text=True,
            )
        except OSError:
            self._leave()
            raise
        time.sleep(STARTUP_S)

    def __enter__(self) -> RosTraffic:
        return self

    def __exit__(self, *exc) -> None:
        """A run that failed before __call__ leaves no listener (it would run for a day)."""
        if self.listener.poll() is None:
            self.listener.kill()
            self.listener.communicate()
        self._leave()

    def _leave(self) -> None:
        if not self._left:
            self._left = True
            self.ros.stop()

    def __call__(self, stop: threading.Event) -> dict:
        from dataclasses import replace

        from hardware.protocols import Frame, HeadPose

        index, next_t, started = 0, time.monotonic(), time.monotonic()
        while not stop.is_set():
            t = index / FPS
            pose = HeadPose(10.0 * np.sin(t), 0.0)
            self.board.frame(Frame(t, self.image, index), "follow_face", pose)
            self.board.step(replace(self.step, frame_index=index, t=t, pose=pose))
            index += 1
            next_t += 1.0 / FPS
            stop.wait(max(next_t - time.monotonic(), 0.0))
        seconds = time.monotonic() - started
        self._leave()
        self.listener.terminate()
        out, _ = self.listener.communicate(timeout=10)
        figures = json.loads(out) if out.strip() else {}
        figures["ros_messages_sent"] = dict(self.ros.counts)
        figures["ros_seconds"] = round(seconds, 1)
        return figures


def _room_frame():
    """A frame of the simulated room with the person in it, and a follow step of it."""
    from hardware.protocols import HeadPose
    from hardware.sim import SimulatedCamera, walk_scenario
    from perception.geometry import Box, Detection
    from perception.tracker import Track
    from states.follow_face import FollowStep

    world = walk_scenario(0)
    camera = SimulatedCamera(world, 640, 480)
    camera.open()
    world.head.open()
    image = camera.read().image
    box = Box(290.0, 180.0, 350.0, 250.0)
    track = Track(box, (0.0, 0.0), 0.0, 0.0, 10, True, track_id=1)
    step = FollowStep(
        0, 0.0, HeadPose(0.0, 0.0), (Detection(box, 8),), track, None, False, (track,)
    )
    return image, step


def listen(domain: int, seconds: float) -> dict:
    """Subscribe to Eva's joint states for `seconds` (or until SIGTERM); arrival figures,
    each taken in the DDS listener's callback as the sample comes in."""
    import signal

    from cyclonedds.core import Listener
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from app.ros import messages as m
    from app.ros.network import ros_qos

    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopped.set())
    latencies: list[float] = []

    def arrived(reader) -> None:
        now = time.time()
        for sample in reader.take(N=100):
            if isinstance(sample, m.JointState):
                sent = sample.header.stamp.sec + sample.header.stamp.nanosec * 1e-9
                latencies.append(1000.0 * (now - sent))

    participant = DomainParticipant(domain)
    qos = ros_qos()
    topic = Topic(participant, "rt/eva/joint_states", m.JointState, qos=qos)
    reader = DataReader(participant, topic, qos=qos, listener=Listener(on_data_available=arrived))
    stopped.wait(seconds)
    del reader
    if not latencies:
        return {"ros_latency_samples": 0}
    return {
        "ros_latency_samples": len(latencies),
        "ros_latency_ms_p50": round(float(np.percentile(latencies, 50)), 2),
        "ros_latency_ms_p95": round(float(np.percentile(latencies, 95)), 2),
    }


if __name__ == "__main__":
    print(json.dumps(listen(int(sys.argv[1]), float(sys.argv[2]))))
