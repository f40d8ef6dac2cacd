"""geometry.Pinhole: the one camera model of the colour camera, the depth camera and the head."""

import math

import numpy as np
import pytest

from geometry import Pinhole


def test_from_fov_puts_the_image_edges_at_half_the_field_of_view():
    camera = Pinhole.from_fov(640, 480, (58.0, 45.0))
    assert (camera.cx, camera.cy) == (320.0, 240.0)
    assert camera.angles_of(0, 0) == pytest.approx((29.0, 22.5))
    assert camera.pixel_of(-29.0, -22.5) == pytest.approx((640.0, 480.0))


def test_defaults_are_the_kinect_depth_camera():
    assert Pinhole() == Pinhole(640, 480, 525.0, 525.0, 319.5, 239.5)


def test_directions_behind_the_image_plane_are_infinitely_far_out_on_their_side():
    camera = Pinhole.from_fov(640, 480, (58.0, 45.0))
    assert camera.u_of(95.0) == -math.inf and camera.u_of(-90.0) == math.inf
    assert camera.v_of(120.0) == -math.inf


def test_project_and_rays_are_inverse():
    camera = Pinhole()
    points = np.array([[0.1, -0.2, 0.8], [-0.3, 0.05, 1.7], [0.0, 0.0, 2.0]])
    u, v = camera.project(points)
    assert (u[2], v[2]) == (camera.cx, camera.cy)  # on the optical axis
    x, y = camera.rays(u, v)
    np.testing.assert_allclose(np.stack([x, y], axis=1), points[:, :2] / points[:, 2:])


def test_angles_and_projection_agree():
    # A point 10 degrees left of the axis (x is to the right) lies where pixel_of puts it.
    camera = Pinhole.from_fov(320, 240, (60.0, 45.0))
    left = math.radians(10.0)
    u, _ = camera.project(np.array([[-math.sin(left), 0.0, math.cos(left)]]))
    assert u[0] == pytest.approx(camera.u_of(10.0))
