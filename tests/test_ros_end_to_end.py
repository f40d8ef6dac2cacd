"""`eva run --sim --ros` in a child process, seen from this process's own DDS participant on
a private domain over loopback: joint states, faces and the state arrive; "follow me",
"stop" and "goodbye" sent on /eva/command change the state; the child ends cleanly and
its sockets stay on the loopback interface."""

import json
import os
import random
import shutil
import subprocess
import sys
import time

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds is not installed (the [ros] extra)")

from app.ros.network import LOOPBACK_CONFIG, use_loopback_unless_configured  # noqa: E402

use_loopback_unless_configured()  # before this process's first participant

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from app.ros import messages as m  # noqa: E402
from app.ros.network import ros_qos  # noqa: E402

CONFIG = '[speaker]\nkind = "transcript"\n[objects]\ndepth = "none"\n[ros]\ncamera = "raw"\n'


def eva(tmp_path, domain: int, *extra: str, environ=None) -> subprocess.Popen:
    (tmp_path / "eva.toml").write_text(CONFIG)
    (tmp_path / "none.txt").write_text("# commands come over ROS 2\n")
    env = dict(os.environ if environ is None else environ)
    env.update({"ROS_DOMAIN_ID": str(domain), "CYCLONEDDS_URI": LOOPBACK_CONFIG})
    args = ["run", "--sim", "--ros", "--config", tmp_path / "eva.toml"]
    args += ["--commands", tmp_path / "none.txt", *extra]
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


class Peer:
    """This process on the domain: readers of Eva's topics, a writer of commands."""

    def __init__(self, domain: int):
        self.participant = p = DomainParticipant(domain)
        qos = ros_qos()

        def read(name, kind):
            return DataReader(p, Topic(p, f"rt/eva/{name}", kind, qos=qos), qos=qos), kind

        self.readers = {
            "joint_states": read("joint_states", m.JointState),
            "faces": read("faces", m.String),
            "state": read("state", m.String),
            "heard": read("heard", m.String),
        }
        topic = Topic(p, "rt/eva/command", m.String, qos=qos)
        self.commands = DataWriter(p, topic, qos=qos)
        self.got: dict[str, list] = {key: [] for key in self.readers}

    def poll(self) -> None:
        for key, (reader, kind) in self.readers.items():
            # (not of the kind: cyclonedds' note that a writer has gone)
            self.got[key] += [s for s in reader.take(N=200) if isinstance(s, kind)]

    def states(self) -> list[str]:
        return [json.loads(s.data)["state"] for s in self.got["state"]]

    def until(self, check, what: str, process: subprocess.Popen, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.poll()
            if check():
                return
            if process.poll() is not None:
                raise AssertionError(f"eva ended while waiting for {what}: {process.stderr.read()}")
            time.sleep(0.05)
        raise AssertionError(f"no {what} within {timeout} s; states {self.states()}")


def udp_sockets(pid: int) -> list[tuple[str, str]]:
    """(local, peer) addresses of the UDP sockets of process `pid`, from `ss -uanp`."""
    out = subprocess.run(["ss", "-uanp"], capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in out.splitlines() if f"pid={pid}," in line]
    return [(row[3], row[4]) for row in rows]


def test_a_ros2_peer_sees_eva_and_commands_it(tmp_path):
    domain = random.randint(100, 200)
    process = eva(tmp_path, domain)
    try:
        peer = Peer(domain)
        peer.until(lambda: "main" in peer.states(), "state main", process)
        peer.until(lambda: len(peer.got["joint_states"]) >= 10, "joint states", process)
        joint = peer.got["joint_states"][-1]
        assert list(joint.name) == ["pan", "tilt"] and len(joint.position) == 2
        if shutil.which("ss"):
            sockets = udp_sockets(process.pid)
            assert sockets, "eva has no UDP sockets while on the domain"
            for local, remote in sockets:
                # Cyclone binds its receive sockets to any address (0.0.0.0) and sends from
                # the loopback address; nothing is sent or bound elsewhere.
                assert local.rsplit(":", 1)[0] in {"127.0.0.1", "0.0.0.0"}, local
                assert remote.rsplit(":", 1)[0] in {"0.0.0.0", "*", "127.0.0.1"}, remote

        peer.commands.write(m.String("follow me"))
        peer.until(lambda: "follow_face" in peer.states(), "state follow_face", process)
        followed = lambda: any(  # noqa: E731
            face["followed"] for s in peer.got["faces"] for face in json.loads(s.data)["faces"]
        )
        peer.until(followed, "a followed face on /eva/faces", process)

        peer.commands.write(m.String("stop"))
        peer.until(
            lambda: peer.states()[-1] == "main" and peer.states().count("main") > 1,
            "state main after stop",
            process,
        )
        peer.commands.write(m.String("goodbye"))
        assert process.wait(timeout=60) == 0, process.stderr.read()
        peer.poll()
        heard = [json.loads(s.data) for s in peer.got["heard"]]
        assert [h["text"] for h in heard] == ["follow me", "stop", "goodbye"]
        assert [h["intent"]["name"] for h in heard] == ["follow", "stop", "goodbye"]
        assert peer.states()[-1] == "end"
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
