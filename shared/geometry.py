"""Camera and robot geometry shared by motion, pose and the report.

Frames (REP-103 / REP-105):

* camera optical frame: x right, y down, z along the optical axis (what a pinhole model gives);
* ``base_link``: origin on the floor under the robot's centre, x forward, y left, z up;
* ``map`` (or ``odom``): the planar world frame of the robot pose, yaw counter-clockwise.

Depth is the Z coordinate along the optical axis (what Kinect-like sensors and the simulator
report), not the Euclidean range along the ray. The camera sits on the robot at ``height_m``
above the floor, ``forward_m`` ahead of and ``left_m`` to the left of the base origin, pitched
down by ``pitch_rad`` (positive looks at the floor) and not rolled or yawed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from shared.schemas import CameraIntrinsics


def kinect_intrinsics() -> CameraIntrinsics:
    """The Kinect-v1-like 640x480 colour intrinsics used by default (and by the simulator)."""
    return CameraIntrinsics(fx=575.0, fy=575.0, cx=319.5, cy=239.5, width=640, height=480)


class CameraMount(BaseModel):
    """Where the camera is on the robot (camera-to-base extrinsics).

    The defaults are the simulator's camera (1.2 m high, 0.1 m ahead, tilted 10 degrees *up*). The
    simulator renders through this model too (``services.sim.camera_view.CameraView.from_robot``);
    its ``CameraSettings.pitch_deg`` is positive upward and ``CameraSettings.mount()`` converts it.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    height_m: float = Field(default=1.2, ge=0.0, le=3.0, description="optical centre above the floor, m")
    pitch_rad: float = Field(
        default=math.radians(-10.0), ge=-math.pi / 2, le=math.pi / 2,
        description="downward tilt of the optical axis (REP-103 pitch: positive looks down), rad",
    )
    forward_m: float = Field(default=0.1, ge=-2.0, le=2.0, description="optical centre ahead of base origin, m")
    left_m: float = Field(default=0.0, ge=-2.0, le=2.0, description="optical centre left of base origin, m")

    def rotation(self) -> np.ndarray:
        """3x3 matrix whose columns are the optical x, y, z axes expressed in ``base_link``."""
        s, c = math.sin(self.pitch_rad), math.cos(self.pitch_rad)
        right = (0.0, -1.0, 0.0)
        down = (-s, 0.0, -c)
        forward = (c, 0.0, -s)
        return np.array([right, down, forward], dtype=np.float64).T

    def translation(self) -> np.ndarray:
        return np.array([self.forward_m, self.left_m, self.height_m], dtype=np.float64)


@dataclass(frozen=True)
class PlanarPoint:
    """A point on the floor plane of some frame (metres)."""

    x: float
    y: float

    @property
    def distance(self) -> float:
        return math.hypot(self.x, self.y)

    @property
    def bearing(self) -> float:
        """Angle from the frame's x axis, CCW positive (left of the robot is positive)."""
        return math.atan2(self.y, self.x)


def back_project(u: np.ndarray | float, v: np.ndarray | float, depth_m: np.ndarray | float,
                 intrinsics: CameraIntrinsics) -> np.ndarray:
    """Pixel (u, v) with optical-axis depth -> points in the camera optical frame, shape (..., 3)."""
    z = np.asarray(depth_m, dtype=np.float64)
    x = (np.asarray(u, dtype=np.float64) - intrinsics.cx) * z / intrinsics.fx
    y = (np.asarray(v, dtype=np.float64) - intrinsics.cy) * z / intrinsics.fy
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def project(points_optical: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Inverse of :func:`back_project`: optical-frame points (..., 3) -> pixels (..., 2)."""
    p = np.asarray(points_optical, dtype=np.float64)
    z = p[..., 2]
    return np.stack((intrinsics.fx * p[..., 0] / z + intrinsics.cx,
                     intrinsics.fy * p[..., 1] / z + intrinsics.cy), axis=-1)


def camera_to_base(points_optical: np.ndarray, mount: CameraMount) -> np.ndarray:
    """Optical-frame points (..., 3) -> ``base_link`` points (..., 3)."""
    return np.asarray(points_optical, dtype=np.float64) @ mount.rotation().T + mount.translation()


def base_to_camera(points_base: np.ndarray, mount: CameraMount) -> np.ndarray:
    """``base_link`` points (..., 3) -> optical-frame points (..., 3)."""
    return (np.asarray(points_base, dtype=np.float64) - mount.translation()) @ mount.rotation()


def target_in_base(u: float, v: float, depth_m: float, intrinsics: CameraIntrinsics,
                   mount: CameraMount, max_depth_m: float = 10.0, behind_surface_m: float = 0.0) -> PlanarPoint | None:
    """The person's floor position in ``base_link`` from the box centre and its depth.

    The depth camera sees the front of the body; ``behind_surface_m`` moves the point that far
    further along the horizontal line of sight, to the body's axis (half the chest depth).
    Returns None when the measurement cannot be a person in front of the camera: depth not
    finite, not positive (the tracker's -1 means "no depth") or beyond ``max_depth_m``, or a
    non-finite pixel.
    """
    if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(depth_m)):
        return None
    if depth_m <= 0.0 or depth_m > max_depth_m:
        return None
    point = camera_to_base(back_project(u, v, depth_m, intrinsics), mount)
    x, y = float(point[0]), float(point[1])
    if behind_surface_m:
        dx, dy = x - mount.forward_m, y - mount.left_m
        sight = math.hypot(dx, dy)
        if sight > 1e-9:
            x, y = x + behind_surface_m * dx / sight, y + behind_surface_m * dy / sight
    return PlanarPoint(x, y)


def robot_to_map(point: PlanarPoint, robot_x: float, robot_y: float, robot_yaw: float) -> PlanarPoint:
    """A ``base_link`` floor point -> the frame of the robot pose (x, y, yaw)."""
    c, s = math.cos(robot_yaw), math.sin(robot_yaw)
    return PlanarPoint(robot_x + c * point.x - s * point.y, robot_y + s * point.x + c * point.y)


def map_to_robot(point: PlanarPoint, robot_x: float, robot_y: float, robot_yaw: float) -> PlanarPoint:
    """Inverse of :func:`robot_to_map`."""
    dx, dy = point.x - robot_x, point.y - robot_y
    c, s = math.cos(robot_yaw), math.sin(robot_yaw)
    return PlanarPoint(c * dx + s * dy, -s * dx + c * dy)


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
