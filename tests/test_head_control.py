"""Pixel error to pan/tilt goals: sign conventions, dead band, limits, and the search scan."""

import time

import pytest

from geometry import Pinhole
from hardware.protocols import DeviceError, HeadPose, JointLimits
from states.head_control import GoalSender, HeadController, SearchScan

GEOMETRY = Pinhole.from_fov(640, 480, (58.0, 45.0))
LIMITS = JointLimits(-90, 90, -30, 30)


def controller(**kwargs):
    return HeadController(GEOMETRY, LIMITS, lead_s=0.0, **kwargs)


def test_pixel_and_angle_are_inverse():
    for u, v in [(0, 0), (320, 240), (600, 100), (17.5, 470)]:
        left, up = GEOMETRY.angles_of(u, v)
        assert GEOMETRY.pixel_of(left, up) == pytest.approx((u, v))
    assert GEOMETRY.angles_of(0, 240)[0] == pytest.approx(29.0)  # image edge = half the FOV


def test_face_left_of_centre_turns_head_left_and_up_turns_up():
    goal = controller().goal((100, 240), HeadPose(10, 0))
    assert goal.pan > 10 and goal.tilt == pytest.approx(0)
    goal = controller().goal((320, 60), HeadPose(0, 5))
    assert goal.tilt > 5 and goal.pan == pytest.approx(0)
    goal = controller().goal((600, 400), HeadPose(0, 0))
    assert goal.pan < 0 and goal.tilt < 0


def test_goal_centres_the_target_exactly():
    pose = HeadPose(12.0, -4.0)
    left, up = GEOMETRY.angles_of(500, 120)
    goal = controller().goal((500, 120), pose)
    assert goal == HeadPose(pytest.approx(12.0 + left), pytest.approx(-4.0 + up))


def test_dead_band_holds_the_head():
    assert controller(deadband=0.03).goal((330, 245), HeadPose(0, 0)) is None
    assert controller(deadband=0.03).goal((360, 240), HeadPose(0, 0)) is not None


def test_goals_are_clamped_to_joint_limits():
    goal = controller().goal((0, 0), HeadPose(85, 28))
    assert goal == HeadPose(90, 30)
    goal = controller().goal((640, 480), HeadPose(-89, -29))
    assert goal == HeadPose(-90, -30)


def test_velocity_leads_the_target():
    still = HeadController(GEOMETRY, LIMITS, lead_s=0.2).goal((400, 240), HeadPose(0, 0))
    moving = HeadController(GEOMETRY, LIMITS, lead_s=0.2).goal(
        (400, 240), HeadPose(0, 0), velocity=(100, 0)
    )
    assert moving.pan < still.pan  # moving right: aim further right


def test_shift_for_turn_moves_scene_against_the_turn():
    dx, dy = GEOMETRY.shift_for_turn(320, 240, d_pan=5, d_tilt=0)
    assert dx > 0 and dy == pytest.approx(0)  # head turns left, the world slides right
    dx, dy = GEOMETRY.shift_for_turn(320, 240, d_pan=0, d_tilt=5)
    assert dy > 0  # head tilts up, the world slides down


def test_scan_first_looks_where_the_face_went_then_sweeps_within_limits():
    scan = SearchScan(LIMITS, speed_dps=45, hold_s=2.0, overshoot_deg=20)
    scan.start(10.0, HeadPose(80, 3), direction=+1)
    assert scan.goal(10.5).pan == 90  # 80 + 20, clamped
    pans = [scan.goal(12.0 + i * 0.1).pan for i in range(200)]
    assert all(-90 <= p <= 90 for p in pans)
    assert min(pans) == pytest.approx(-90, abs=5) and max(pans) == pytest.approx(90, abs=5)
    # It moves at the scan speed.
    assert abs(scan.goal(13.0).pan - scan.goal(12.0).pan) == pytest.approx(45, abs=1)


def test_scan_sweeps_the_way_the_face_went_first():
    scan = SearchScan(LIMITS, speed_dps=45, hold_s=1.0, overshoot_deg=0)
    scan.start(0.0, HeadPose(0, 0), direction=-1)
    assert scan.goal(2.0).pan == pytest.approx(-45)
    scan.start(0.0, HeadPose(0, 0), direction=+1)
    assert scan.goal(2.0).pan == pytest.approx(45)


class _RecordingHead:
    """A head that records goals (and can fail), standing in for a slow servo bus."""

    name = "recording head"
    limits = LIMITS

    def __init__(self, delay_s=0.0):
        self.goals = []
        self.delay_s = delay_s
        self.fail = False

    def move_to(self, goal):
        if self.fail:
            raise DeviceError(self.name, "no status packet")
        time.sleep(self.delay_s)
        self.goals.append(goal)


def test_goal_sender_sends_only_the_newest_goal_at_its_fixed_rate():
    head = _RecordingHead(delay_s=0.02)
    sender = GoalSender(head, rate_hz=20.0)
    started = time.monotonic()
    sender.start()
    for i in range(40):  # goals arrive far faster than the bus takes them
        sender.submit(HeadPose(float(i), 0.0))
        time.sleep(0.002)
    time.sleep(0.2)
    sender.stop()
    running_s = time.monotonic() - started
    assert head.goals[-1] == HeadPose(39.0, 0.0)  # the last goal always goes out
    # stale goals were replaced, not queued: no more went out than 20 Hz allows (a slow
    # machine stretches the loop above, and with it what the rate allows)
    assert len(head.goals) <= 20.0 * running_s + 2
    assert len(head.goals) < 40


def test_goal_sender_reports_a_bus_error_on_the_next_submit():
    head = _RecordingHead()
    sender = GoalSender(head, rate_hz=100.0)
    sender.start()
    head.fail = True
    sender.submit(HeadPose(1.0, 0.0))
    time.sleep(0.1)
    with pytest.raises(DeviceError, match="no status packet"):
        sender.submit(HeadPose(2.0, 0.0))
    sender.stop()
