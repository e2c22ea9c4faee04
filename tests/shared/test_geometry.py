"""Back-projection through intrinsics and camera-to-base extrinsics, and planar transforms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.geometry import (
    CameraMount,
    PlanarPoint,
    back_project,
    base_to_camera,
    camera_to_base,
    kinect_intrinsics,
    map_to_robot,
    project,
    robot_to_map,
    target_in_base,
    wrap_angle,
)
from shared.schemas import CameraIntrinsics

K = kinect_intrinsics()


def test_principal_point_lies_on_the_optical_axis() -> None:
    np.testing.assert_allclose(back_project(319.5, 239.5, 2.0, K), [0.0, 0.0, 2.0])


def test_known_pixel_offsets_scale_with_depth_over_focal_length() -> None:
    # 115 px right of and 57.5 px below the principal point at 3 m: x = 115*3/575, y = 57.5*3/575
    np.testing.assert_allclose(back_project(434.5, 297.0, 3.0, K), [0.6, 0.3, 3.0])


def test_level_camera_maps_optical_axes_to_rep103() -> None:
    mount = CameraMount(height_m=1.0, pitch_rad=0.0, forward_m=0.1, left_m=0.0)
    # right in the image -> negative y (robot's right); down in the image -> lower z
    np.testing.assert_allclose(camera_to_base(np.array([0.6, 0.3, 3.0]), mount), [3.1, -0.6, 0.7])


def test_pitched_camera_optical_axis_hits_the_floor_where_trigonometry_says() -> None:
    mount = CameraMount(height_m=1.0, pitch_rad=math.radians(30.0), forward_m=0.0)
    # the axis leaves at 30 deg down from 1 m height: it meets the floor at range 2 m
    point = camera_to_base(back_project(K.cx, K.cy, 2.0, K), mount)
    np.testing.assert_allclose(point, [2.0 * math.cos(math.radians(30.0)), 0.0, 0.0], atol=1e-12)


def test_pitched_camera_image_rows_below_centre_look_closer() -> None:
    mount = CameraMount(height_m=1.0, pitch_rad=math.radians(20.0))
    near = target_in_base(K.cx, K.cy + 100.0, 2.0, K, mount)
    far = target_in_base(K.cx, K.cy - 100.0, 2.0, K, mount)
    assert near is not None and far is not None
    assert near.x < far.x


def test_target_in_base_reads_a_person_on_the_left() -> None:
    mount = CameraMount(height_m=0.9, pitch_rad=0.0, forward_m=0.0)
    point = target_in_base(K.cx - 115.0, K.cy, 2.5, K, mount)
    assert point is not None
    assert point.x == pytest.approx(2.5)
    assert point.y == pytest.approx(0.5)
    assert point.bearing == pytest.approx(math.atan2(0.5, 2.5))
    assert point.distance == pytest.approx(math.hypot(2.5, 0.5))


@pytest.mark.parametrize("depth", [-1.0, 0.0, float("nan"), float("inf"), 12.0])
def test_invalid_depth_gives_no_position(depth: float) -> None:
    assert target_in_base(K.cx, K.cy, depth, K, CameraMount(), max_depth_m=10.0) is None


def test_non_finite_pixel_gives_no_position() -> None:
    assert target_in_base(float("nan"), K.cy, 2.0, K, CameraMount()) is None


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(0.5, 8.0), y=st.floats(-3.0, 3.0), z=st.floats(0.0, 1.8),
    pitch=st.floats(-0.5, 0.6), height=st.floats(0.2, 1.5), forward=st.floats(-0.3, 0.3),
)
def test_projection_and_back_projection_round_trip(x: float, y: float, z: float, pitch: float,
                                                   height: float, forward: float) -> None:
    mount = CameraMount(height_m=height, pitch_rad=pitch, forward_m=forward)
    optical = base_to_camera(np.array([x, y, z]), mount)
    if optical[2] < 0.3:
        return  # behind or at the camera: not imageable
    intr = CameraIntrinsics(fx=500.0, fy=520.0, cx=320.0, cy=240.0, width=640, height=480)
    uv = project(optical, intr)
    back = camera_to_base(back_project(uv[0], uv[1], optical[2], intr), mount)
    np.testing.assert_allclose(back, [x, y, z], atol=1e-9)


def test_back_projection_is_vectorised() -> None:
    pts = back_project(np.array([319.5, 434.5]), np.array([239.5, 297.0]), np.array([2.0, 3.0]), K)
    assert pts.shape == (2, 3)
    np.testing.assert_allclose(pts[1], [0.6, 0.3, 3.0])


def test_robot_to_map_rotates_then_translates() -> None:
    mapped = robot_to_map(PlanarPoint(1.0, 0.0), 1.0, 2.0, math.pi / 2)
    assert (mapped.x, mapped.y) == pytest.approx((1.0, 3.0))
    mapped = robot_to_map(PlanarPoint(2.0, 1.0), -1.0, 0.5, math.pi)
    assert (mapped.x, mapped.y) == pytest.approx((-3.0, -0.5))


@settings(max_examples=40, deadline=None)
@given(px=st.floats(-5, 5), py=st.floats(-5, 5), rx=st.floats(-9, 9), ry=st.floats(-9, 9),
       yaw=st.floats(-7, 7))
def test_map_to_robot_inverts_robot_to_map(px: float, py: float, rx: float, ry: float, yaw: float) -> None:
    back = map_to_robot(robot_to_map(PlanarPoint(px, py), rx, ry, yaw), rx, ry, yaw)
    assert (back.x, back.y) == pytest.approx((px, py), abs=1e-9)


def test_wrap_angle() -> None:
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_default_mount_agrees_with_the_simulated_camera() -> None:
    sim_camera = pytest.importorskip("services.sim.camera_view", reason="simulator not present")
    cam = sim_camera.CameraSettings()
    intr = cam.intrinsics()
    grid = (np.zeros(cam.width), np.zeros(cam.height))
    view = sim_camera.CameraView.from_robot(cam, 2.0, -1.0, 0.7, grid)
    ahead = [(2.5, 0.4, 1.0), (4.0, -1.2, 0.3), (1.5, 0.2, 1.6)]  # base_link x, y, z
    world = np.array([[*(lambda p: (p.x, p.y))(robot_to_map(PlanarPoint(x, y), 2.0, -1.0, 0.7)), z]
                      for x, y, z in ahead])
    cam_pts = view.to_camera(world)
    uv = view.project(cam_pts)
    for (u, v), z, truth in zip(uv, cam_pts[:, 2], world):
        in_base = target_in_base(u, v, z, intr, CameraMount())
        assert in_base is not None
        in_map = robot_to_map(in_base, 2.0, -1.0, 0.7)
        assert (in_map.x, in_map.y) == pytest.approx((truth[0], truth[1]), abs=1e-9)


def test_the_seen_surface_is_moved_back_to_the_body_axis_along_the_line_of_sight() -> None:
    mount = CameraMount(height_m=1.0, pitch_rad=0.0, forward_m=0.2, left_m=0.0)
    # surface point 2 m ahead of and 1 m left of the camera
    surface = target_in_base(K.cx - 287.5, K.cy, 2.0, K, mount)
    axis = target_in_base(K.cx - 287.5, K.cy, 2.0, K, mount, behind_surface_m=0.1)
    assert surface is not None and axis is not None
    assert (surface.x, surface.y) == pytest.approx((2.2, 1.0))
    shift = (axis.x - surface.x, axis.y - surface.y)
    assert math.hypot(*shift) == pytest.approx(0.1)
    assert shift[1] / shift[0] == pytest.approx(1.0 / 2.0)  # along the camera's line of sight
