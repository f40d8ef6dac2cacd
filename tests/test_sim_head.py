"""Physics and protocol of the simulated pan/tilt head."""

import numpy as np
import pytest

from hardware.protocols import DeviceError, HeadPose, JointLimits, PanTiltHead
from hardware.sim.head import AX12_STEP_DEG, SimulatedHead

SPEED, ACCEL = 300.0, 1500.0


def opened(**kwargs) -> SimulatedHead:
    head = SimulatedHead(**kwargs)
    head.open()
    return head


def trajectory(head: SimulatedHead, seconds: float, dt: float) -> np.ndarray:
    """Exact (pan, tilt) after each step, starting with the pose before the first."""
    poses = [head.pose_exact()]
    for _ in range(round(seconds / dt)):
        head.step(dt)
        poses.append(head.pose_exact())
    return np.asarray([(p.pan, p.tilt) for p in poses])


def test_implements_the_protocol():
    head = SimulatedHead()
    assert isinstance(head, PanTiltHead)
    assert head.name == "simulated head"
    assert head.limits == JointLimits(-90.0, 90.0, -30.0, 30.0)


def test_commands_before_open_or_after_close_raise():
    head = SimulatedHead()
    for command in (lambda: head.move_to(HeadPose(10, 0)), head.position):
        with pytest.raises(DeviceError, match="simulated head"):
            command()
    head.open()
    head.move_to(HeadPose(10, 0))
    head.close()
    with pytest.raises(DeviceError):
        head.move_to(HeadPose(0, 0))


@pytest.mark.parametrize("dt", [0.001, 1 / 30, 0.05])
def test_never_exceeds_speed_or_acceleration_and_lands_without_overshoot(dt):
    head = opened()
    head.move_to(HeadPose(60.0, -20.0))
    path = trajectory(head, 1.0, dt)
    velocity = np.diff(path, axis=0) / dt  # mean speed over each step
    accel = np.diff(velocity, axis=0) / dt
    assert np.abs(velocity).max() <= SPEED + 1e-6
    assert np.abs(accel).max() <= ACCEL * (1 + 1e-6)
    assert np.all(np.diff(path[:, 0]) >= -1e-12) and path[:, 0].max() <= 60.0 + 1e-9
    assert np.all(np.diff(path[:, 1]) <= 1e-12) and path[:, 1].min() >= -20.0 - 1e-9
    assert head.pose_exact() == HeadPose(60.0, -20.0)
    assert head.velocity() == HeadPose(0.0, 0.0)


def test_motion_is_time_optimal_and_independent_of_step_size():
    # 60 degrees at 1500 deg/s^2 peaks at exactly 300 deg/s halfway, at t=0.2 s,
    # and arrives at t=0.4 s.
    fine, coarse = opened(), opened()
    for head in (fine, coarse):
        head.move_to(HeadPose(60.0, 0.0))
    trajectory(fine, 0.2, 0.001)
    coarse.step(0.2)
    for head in (fine, coarse):
        assert head.pose_exact().pan == pytest.approx(30.0, abs=1e-9)
        assert head.velocity().pan == pytest.approx(SPEED, abs=1e-6)
    coarse.step(0.1999)
    assert coarse.pose_exact().pan < 60.0
    coarse.step(0.0001)
    assert coarse.pose_exact().pan == pytest.approx(60.0, abs=1e-9)


def test_long_moves_cruise_at_the_speed_limit():
    head = opened(max_speed_dps=100.0, max_accel_dps2=1000.0)
    head.move_to(HeadPose(80.0, 0.0))
    head.step(0.5)  # 0.1 s to reach 100 deg/s, 5 degrees; then cruising
    assert head.velocity().pan == pytest.approx(100.0)
    assert head.pose_exact().pan == pytest.approx(5.0 + 100.0 * 0.4)


def test_goals_outside_the_limits_are_clamped():
    head = opened(limits=JointLimits(-45.0, 45.0, -10.0, 20.0))
    head.move_to(HeadPose(200.0, -90.0))
    assert head.goal() == HeadPose(45.0, -10.0)
    head.step(2.0)
    assert head.pose_exact() == HeadPose(45.0, -10.0)
    head.move_to(HeadPose(-1000.0, 1000.0))
    head.step(2.0)
    assert head.pose_exact() == HeadPose(-45.0, 20.0)


def test_a_new_goal_replaces_the_old_one_mid_motion():
    head = opened()
    head.move_to(HeadPose(80.0, 0.0))
    head.step(0.15)  # accelerating: 225 deg/s at 16.875 degrees
    assert head.pose_exact().pan == pytest.approx(16.875)
    head.move_to(HeadPose(-20.0, 0.0))
    dt = 0.002
    path = trajectory(head, 1.0, dt)[:, 0]
    accel = np.diff(path, 2) / dt**2
    assert np.abs(accel).max() <= ACCEL * (1 + 1e-6)
    # Momentum carries it on by v^2 / 2a = 16.875 degrees before it turns back.
    assert path.max() == pytest.approx(33.75, abs=1e-6)
    assert path.min() >= -20.0 - 1e-9
    assert path[-1] == pytest.approx(-20.0, abs=1e-9)


def test_torque_off_stops_motion_until_it_is_back_on():
    head = opened()
    head.move_to(HeadPose(80.0, 10.0))
    head.step(0.1)
    head.set_torque(False)
    stopped = head.pose_exact()
    head.step(1.0)
    head.move_to(HeadPose(-50.0, 0.0))
    head.step(1.0)
    assert head.pose_exact() == stopped
    head.set_torque(True)
    head.step(1.0)
    assert head.pose_exact() == HeadPose(-50.0, 0.0)


def test_position_reads_back_in_ax12_steps():
    head = opened()
    head.move_to(HeadPose(10.1, -7.3))
    head.step(1.0)
    read = head.position()
    for value, exact in ((read.pan, 10.1), (read.tilt, -7.3)):
        steps = value / AX12_STEP_DEG
        assert steps == pytest.approx(round(steps), abs=1e-9)
        assert abs(value - exact) <= AX12_STEP_DEG / 2
    assert read != head.pose_exact()
