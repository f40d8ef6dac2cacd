"""The thesis's box Kalman filter (thesis 4.3) against steps computed by hand."""

import numpy as np
import pytest

from perception.geometry import Box
from perception.kalman import THESIS_Q, THESIS_R, BoxKalman


def test_thesis_matrices():
    kf = BoxKalman()
    phi = kf.Phi(0.04)
    assert np.array_equal(phi[:4, :4], np.eye(4))
    assert np.allclose(phi[:4, 4:], 0.04 * np.eye(4))
    assert np.array_equal(phi[4:, :4], np.zeros((4, 4)))
    assert np.array_equal(kf.C, np.hstack([np.eye(4), np.zeros((4, 4))]))
    assert np.allclose(kf.Q, 0.01 * np.eye(8))
    assert np.allclose(kf.R, 42.25 * np.eye(4))


def test_predict_then_correct_matches_hand_computation():
    r, q, vvar, dt = THESIS_R, THESIS_Q, 100.0**2, 0.04
    kf = BoxKalman(initial_velocity_var=vvar)
    kf.initialize(Box(0, 0, 10, 10))
    kf.predict(dt)
    # Each coordinate is an independent (position, velocity) pair with P0 = diag(r, vvar).
    p_pp = r + dt * dt * vvar + q
    p_pv = dt * vvar
    p_vv = vvar + q
    assert kf.P[0, 0] == pytest.approx(p_pp)
    assert kf.P[0, 4] == pytest.approx(p_pv)
    assert kf.P[4, 4] == pytest.approx(p_vv)
    assert kf.P[0, 1] == 0.0  # coordinates stay uncorrelated

    kf.correct(Box(2, 0, 12, 10))  # x1 and x2 measured 2 px right of the prediction
    s = p_pp + r
    k_pos, k_vel = p_pp / s, p_pv / s
    assert kf.box.x1 == pytest.approx(k_pos * 2)
    assert kf.box.x2 == pytest.approx(10 + k_pos * 2)
    assert kf.box.y1 == pytest.approx(0.0)
    assert kf.x[4] == pytest.approx(k_vel * 2)
    assert kf.P[0, 0] == pytest.approx((1 - k_pos) * p_pp)
    assert kf.P[4, 4] == pytest.approx(p_vv - p_pv * p_pv / s)


def test_velocity_carries_prediction_between_detections():
    kf = BoxKalman()
    kf.initialize(Box(100, 100, 150, 150))
    t = 0.0
    for i in range(1, 40):  # a box moving right at 100 px/s, detected every frame
        t = i * 0.04
        kf.predict(0.04)
        kf.correct(Box(100 + 100 * t, 100, 150 + 100 * t, 150))
    vx, vy = kf.velocity
    assert vx == pytest.approx(100, rel=0.15)
    assert abs(vy) < 5
    before = kf.box.x1
    kf.predict(0.2)  # five frames without detection
    assert kf.box.x1 - before == pytest.approx(0.2 * vx)


def test_shift_moves_box_not_velocity():
    kf = BoxKalman()
    kf.initialize(Box(10, 20, 30, 40))
    kf.shift(5, -3)
    assert kf.box == Box(15, 17, 35, 37)
    assert kf.velocity == (0.0, 0.0)


def test_use_before_initialize_and_negative_dt_are_errors():
    kf = BoxKalman()
    with pytest.raises(RuntimeError, match="initialize"):
        kf.predict(0.04)
    kf.initialize(Box(0, 0, 1, 1))
    with pytest.raises(ValueError, match="dt"):
        kf.predict(-0.1)
