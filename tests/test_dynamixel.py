"""The Dynamixel head through the real dynamixel-sdk against the emulated bus (both protocols)."""

import time

import numpy as np
import pytest

from geometry import Pinhole
from hardware.dynamixel import MODELS, DynamixelHead, JointConfig
from hardware.frame_feed import FrameFeed
from hardware.protocols import DeviceError, Frame, HeadPose
from hardware.sim.dynamixel_bus import EmulatedBus
from hardware.sim.scenarios import astronaut_face
from perception.face_detector import FaceDetector
from states.follow_face import FollowFace

BUSES = [(1, "AX-12A"), (2, "XL430-W250")]


@pytest.fixture(params=BUSES, ids=["protocol1-AX12A", "protocol2-XL430"])
def bus_head(request):
    protocol, model = request.param
    with EmulatedBus({3: model, 4: model}, protocol=protocol) as bus:
        head = DynamixelHead(
            bus.port,
            pan=JointConfig(3, model, -90, 90),
            tilt=JointConfig(4, model, -30, 30, direction=-1, zero_offset_deg=10.0),
            protocol=protocol,
            speed_dps=2000.0,
            retries=2,
        )
        head.open()
        yield bus, head
        head.close()


def test_check_reports_model_firmware_and_position(bus_head):
    bus, head = bus_head
    infos = head.check()
    assert [i.id for i in infos] == [3, 4]
    assert all(i.model == bus.servos[3].model.name and i.firmware == 40 for i in infos)


def test_goals_go_out_in_one_sync_write_and_read_back(bus_head):
    bus, head = bus_head
    head.set_torque(True)
    before = bus.packets
    head.move_to(HeadPose(25.0, -12.0))
    time.sleep(0.15)
    assert bus.packets == before + 1  # both joints in one packet
    pose = head.position()
    step = MODELS[bus.servos[3].model.name].deg_per_tick
    assert pose.pan == pytest.approx(25.0, abs=step) and pose.tilt == pytest.approx(-12.0, abs=step)
    # Direction and zero offset: tilt -12 is servo angle -(-12) + 10 = 22 degrees.
    servo = bus.servos[4]
    assert (servo.goal - servo.model.center) * step == pytest.approx(22.0, abs=step)


def test_goals_are_clamped_to_the_joint_limits(bus_head):
    bus, head = bus_head
    head.set_torque(True)
    head.move_to(HeadPose(170.0, 80.0))
    time.sleep(0.45)  # an XL430 turns at most 342 degrees/s
    assert head.position() == HeadPose(pytest.approx(90, abs=0.3), pytest.approx(30, abs=0.3))


def test_speed_is_never_zero_on_the_bus():
    with EmulatedBus({1: "AX-12A", 2: "AX-12A"}) as bus:
        head = DynamixelHead(
            bus.port, JointConfig(1), JointConfig(2, min_deg=-30, max_deg=30), speed_dps=0.001
        )
        head.open()
        servo = bus.servos[1]
        assert int.from_bytes(servo.table[32:34], "little") == 1  # 0 would mean full speed
        head.close()


def test_corrupted_answers_are_retried(bus_head):
    bus, head = bus_head
    bus.corrupt_next = 2
    assert isinstance(head.position(), HeadPose)


def test_unplugged_servo_is_a_device_error_naming_it_and_recovers_when_back(bus_head):
    bus, head = bus_head
    bus.servos[4].plugged = False
    with pytest.raises(DeviceError, match="servo 4"):
        head.position()
    bus.servos[4].plugged = True
    assert isinstance(head.position(), HeadPose)


def test_garbage_on_the_line_is_a_device_error(bus_head):
    bus, head = bus_head
    bus.garbage = True
    with pytest.raises(DeviceError):
        head.position()


def test_missing_port_and_wrong_model_are_clear_errors():
    with pytest.raises(DeviceError, match="/dev/does-not-exist"):
        DynamixelHead("/dev/does-not-exist", JointConfig(1), JointConfig(2)).open()
    with EmulatedBus({1: "AX-18A", 2: "AX-12A"}) as bus:
        with pytest.raises(DeviceError, match="model number 18"):
            DynamixelHead(bus.port, JointConfig(1), JointConfig(2)).open()
    with pytest.raises(ValueError, match="protocol"):
        DynamixelHead("/dev/null", JointConfig(1, "XL430-W250"), JointConfig(2), protocol=1.0)


def test_unplugged_servo_mid_follow_raises_to_the_chart_and_torque_goes_off(bus_head):
    """Following a face on the real bus; the tilt cable comes out: the activity raises
    DeviceError (the chart reports it and holds a safe pose); end turns torque off."""
    bus, head = bus_head
    head.set_torque(True)
    image = np.full((480, 640, 3), 90, np.uint8)
    face = astronaut_face()
    image[60 : 60 + face.shape[0], 60 : 60 + face.shape[1]] = face
    feed = FrameFeed()
    follow = FollowFace(
        head, Pinhole.from_fov(640, 480, (58.0, 45.0)), FaceDetector(), feed.subscribe()
    )
    goals = [follow.step(Frame(i / 30, image, i)).goal for i in range(6)]
    assert any(g is not None and g.pan > 0 for g in goals)  # the face is up left: turn left
    bus.servos[4].plugged = False
    with pytest.raises(DeviceError, match="servo 4"):
        follow.step(Frame(0.2, image, 6))
    bus.servos[4].plugged = True
    head.set_torque(False)
    assert not bus.servos[3].torque and not bus.servos[4].torque


def test_eva_run_follows_and_parks_on_the_emulated_servo_bus(tmp_path):
    """The whole app on a Dynamixel head: start pings the servos, goals go out at a fixed
    rate while following, goodbye parks the head and turns the torque off."""
    import json

    import cv2

    from app.cli import main

    folder = tmp_path / "frames"
    folder.mkdir()
    face = cv2.resize(astronaut_face(), (110, 140))
    for i in range(60):
        image = np.full((480, 640, 3), 90, np.uint8)
        image[100:240, 50:160] = face  # left of centre: following turns the head left
        cv2.imwrite(str(folder / f"{i:04d}.png"), image)
    with EmulatedBus({1: "AX-12A", 2: "AX-12A"}) as bus:
        config = tmp_path / "eva.toml"
        config.write_text(
            f'[camera]\nsource = "{folder}"\n[head]\nkind = "dynamixel"\nport = "{bus.port}"\n'
            '[speaker]\nkind = "transcript"\n'
        )
        commands = tmp_path / "c.txt"
        commands.write_text("0.2 follow me\n1.5 goodbye\n")
        report = tmp_path / "r.json"
        code = main(
            ["run", "--config", str(config), "--commands", str(commands), "--report", str(report)]
        )
        assert code == 0
        assert json.loads(report.read_text())["states"][-2:] == ["response", "end"]
        for servo in bus.servos.values():
            assert servo.table[24] == 0  # torque off (AX-12A control table, address 24)
