"""humanfollow messages <-> ROS 2 messages (rosbags types). Pure functions, no I/O.

Out: ``VelocityCommand`` -> ``Twist``/``TwistStamped``, ``TargetPose`` -> ``PoseStamped`` and a
``TFMessage`` (base_link -> target), ``Health`` -> ``DiagnosticArray``. In: ``Odometry`` and
``PoseWithCovarianceStamped`` -> ``RobotPose`` (yaw from the quaternion, the planar 3x3 block of
the 6x6 covariance). Inputs that are not finite, or whose quaternion is not a rotation, raise
``RosInputError``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from services.ros2 import cdr
from services.ros2.rejects import RosInputError
from services.ros2.settings import Distro
from shared.schemas import Health, RobotPose, TargetPose, VelocityCommand

COVARIANCE_INDICES = (0, 1, 5, 6, 7, 11, 30, 31, 35)
"""Row-major 6x6 (x, y, z, roll, pitch, yaw) entries of the planar (x, y, yaw) 3x3 block."""

LEVELS = {"starting": 0, "running": 0, "degraded": 1, "stopping": 1}
"""diagnostic_msgs/DiagnosticStatus level of a Health state (OK = 0, WARN = 1)."""


def stamp_of(ns: int, distro: Distro = "jazzy") -> Any:  # builtin_interfaces/msg/Time
    return cdr.types(distro)["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ns_of(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header(ns: int, frame_id: str, distro: Distro = "jazzy") -> Any:  # std_msgs/msg/Header
    return cdr.types(distro)["std_msgs/msg/Header"](stamp=stamp_of(ns, distro), frame_id=frame_id)


def _vector(x: float, y: float, z: float, distro: Distro) -> Any:  # geometry_msgs/msg/Vector3
    return cdr.types(distro)["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _yaw_quaternion(yaw: float, distro: Distro) -> Any:  # geometry_msgs/msg/Quaternion
    return cdr.types(distro)["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


# --- out ----------------------------------------------------------------------------------------
def twist(command: VelocityCommand, *, stamped: bool, frame_id: str, stamp_ns: int,
          distro: Distro = "jazzy") -> tuple[str, object]:
    """(msgtype, message) of a velocity command. TwistStamped carries ``stamp_ns``, the send time:
    diff_drive_controller ignores commands whose stamp is older than its ``cmd_vel_timeout``."""
    types = cdr.types(distro)
    body = types[cdr.TWIST](linear=_vector(command.linear, 0.0, 0.0, distro),
                            angular=_vector(0.0, 0.0, command.angular, distro))
    if not stamped:
        return cdr.TWIST, body
    return cdr.TWIST_STAMPED, types[cdr.TWIST_STAMPED](header=header(stamp_ns, frame_id, distro), twist=body)


def pose_stamped(target: TargetPose, *, frame_id: str, distro: Distro = "jazzy") -> object:
    """The person in ``base_link``, facing away from the robot (the bearing as yaw)."""
    types = cdr.types(distro)
    position = types["geometry_msgs/msg/Point"](x=target.robot_x, y=target.robot_y, z=0.0)
    bearing = math.atan2(target.robot_y, target.robot_x)
    pose = types["geometry_msgs/msg/Pose"](position=position, orientation=_yaw_quaternion(bearing, distro))
    return types[cdr.POSE_STAMPED](header=header(target.stamp_ns, frame_id, distro), pose=pose)


def target_transform(target: TargetPose, *, parent: str, child: str, distro: Distro = "jazzy") -> object:
    """``TFMessage`` with one transform parent (base_link) -> child (target)."""
    types = cdr.types(distro)
    transform = types["geometry_msgs/msg/Transform"](
        translation=_vector(target.robot_x, target.robot_y, 0.0, distro),
        rotation=_yaw_quaternion(math.atan2(target.robot_y, target.robot_x), distro))
    stamped = types["geometry_msgs/msg/TransformStamped"](
        header=header(target.stamp_ns, parent, distro), child_frame_id=child, transform=transform)
    return types[cdr.TF_MESSAGE](transforms=[stamped])


def diagnostics(health: Health, *, hardware_id: str, distro: Distro = "jazzy") -> object:
    """One DiagnosticStatus per Health message, its counters as key/values."""
    types = cdr.types(distro)
    pair = types["diagnostic_msgs/msg/KeyValue"]
    values = [pair(key=name, value=str(getattr(health, name)))
              for name in ("frames_in", "frames_out", "dropped", "rejected")]
    status = types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=LEVELS[health.state], name=f"humanfollow/{health.service}",
        message=health.state + (f": {health.detail}" if health.detail else ""),
        hardware_id=hardware_id, values=values)
    return types[cdr.DIAGNOSTIC_ARRAY](header=header(health.stamp_ns, "", distro), status=[status])


# --- in -----------------------------------------------------------------------------------------
def _planar(pose: object, covariance: object, what: str) -> tuple[float, float, float, tuple[float, ...]]:
    p, q = pose.position, pose.orientation  # type: ignore[attr-defined]
    values = np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w], dtype=np.float64)
    cov = np.asarray(covariance, dtype=np.float64)
    if not (np.isfinite(values).all() and np.isfinite(cov).all()):
        raise RosInputError("nan-pose", f"{what} pose or covariance is not finite")
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not 0.9 < norm < 1.1:
        raise RosInputError("nan-pose", f"{what} orientation is not a unit quaternion (norm {norm:.3f})")
    x, y, z, w = (float(v) / norm for v in (q.x, q.y, q.z, q.w))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    if cov.size != 36:
        raise RosInputError("nan-pose", f"{what} covariance has {cov.size} entries, not 36")
    return float(p.x), float(p.y), yaw, tuple(float(cov[i]) for i in COVARIANCE_INDICES)


def odometry_to_pose(msg: object, seq: int, default_frame: str) -> RobotPose:
    """``nav_msgs/Odometry`` (pose of child_frame_id in header.frame_id) -> ``RobotPose``."""
    x, y, yaw, cov = _planar(msg.pose.pose, msg.pose.covariance, "odometry")  # type: ignore[attr-defined]
    frame = str(msg.header.frame_id) or default_frame  # type: ignore[attr-defined]
    return RobotPose(stamp_ns=ns_of(msg.header.stamp), seq=seq, frame_id=frame, x=x, y=y, yaw=yaw,  # type: ignore[attr-defined]
                     covariance=cov, source="odometry")


def slam_to_pose(msg: object, seq: int, default_frame: str) -> RobotPose:
    """``geometry_msgs/PoseWithCovarianceStamped`` (SLAM, AMCL) -> ``RobotPose``."""
    x, y, yaw, cov = _planar(msg.pose.pose, msg.pose.covariance, "SLAM")  # type: ignore[attr-defined]
    frame = str(msg.header.frame_id) or default_frame  # type: ignore[attr-defined]
    return RobotPose(stamp_ns=ns_of(msg.header.stamp), seq=seq, frame_id=frame, x=x, y=y, yaw=yaw,  # type: ignore[attr-defined]
                     covariance=cov, source="slam")
