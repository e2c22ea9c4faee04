"""The differential-drive base: unicycle kinematics, acceleration limits, a command timeout,
wheel odometry that drifts, and a "SLAM" pose with small noise.

The commanded velocity is held until ``command_timeout_s`` of sim time passes without a new
command; then the target velocity is zero and the base brakes at its acceleration limits (a robot
that loses its controller stops). Odometry integrates the measured wheel motion (true motion times
a slightly wrong wheel scale plus a yaw-rate bias) in the ``odom`` frame, which starts at the
robot's initial pose; the SLAM pose is the true pose in ``map`` plus Gaussian noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from shared.geometry import wrap_angle


class RobotSettings(BaseModel):
    """Limits and sensor errors of the simulated base."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_linear: float = Field(default=1.2, gt=0, description="speed limit, m/s")
    max_angular: float = Field(default=2.0, gt=0, description="turn-rate limit, rad/s")
    max_linear_accel: float = Field(default=1.0, gt=0, description="m/s^2")
    max_angular_accel: float = Field(default=4.0, gt=0, description="rad/s^2")
    command_timeout_s: float = Field(default=0.5, gt=0, description="no command this long -> stop")
    odom_scale_error: float = Field(default=0.01, description="wheel odometry distance scale error")
    odom_yaw_bias: float = Field(default=0.004, description="odometry yaw-rate bias, rad/s while moving")
    slam_sigma_xy: float = Field(default=0.02, ge=0, description="SLAM position noise, m")
    slam_sigma_yaw: float = Field(default=0.01, ge=0, description="SLAM heading noise, rad")


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float



def _approach(current: float, target: float, max_step: float) -> float:
    return current + max(-max_step, min(max_step, target - current))


class DiffDriveBase:
    """Integrates velocity commands; pure, stepped by the simulation clock."""

    def __init__(self, settings: RobotSettings, start: Pose2D) -> None:
        self.settings = settings
        self.pose = start
        self.odom = Pose2D(0.0, 0.0, 0.0)
        self.linear = 0.0
        self.angular = 0.0
        self._cmd = (0.0, 0.0)
        self._cmd_time = -math.inf

    def command(self, linear: float, angular: float, now_s: float) -> None:
        """A new velocity command at sim time ``now_s`` (non-finite values are refused)."""
        if not (math.isfinite(linear) and math.isfinite(angular)):
            raise ValueError(f"non-finite velocity command ({linear}, {angular})")
        s = self.settings
        self._cmd = (max(-s.max_linear, min(s.max_linear, linear)),
                     max(-s.max_angular, min(s.max_angular, angular)))
        self._cmd_time = now_s

    def commanded(self, now_s: float) -> tuple[float, float]:
        """The velocity the base is trying to reach (zero once the command timed out)."""
        if now_s - self._cmd_time > self.settings.command_timeout_s:
            return (0.0, 0.0)
        return self._cmd

    def step(self, dt: float, now_s: float) -> None:
        """Advance ``dt`` seconds ending at sim time ``now_s``."""
        s = self.settings
        target_v, target_w = self.commanded(now_s)
        self.linear = _approach(self.linear, target_v, s.max_linear_accel * dt)
        self.angular = _approach(self.angular, target_w, s.max_angular_accel * dt)
        p = self.pose
        mid = p.yaw + 0.5 * self.angular * dt
        self.pose = Pose2D(p.x + self.linear * dt * math.cos(mid), p.y + self.linear * dt * math.sin(mid),
                           wrap_angle(p.yaw + self.angular * dt))
        moving = abs(self.linear) > 1e-4 or abs(self.angular) > 1e-4
        v_odo = self.linear * (1.0 + s.odom_scale_error)
        w_odo = self.angular + (s.odom_yaw_bias if moving else 0.0)
        o = self.odom
        mid_o = o.yaw + 0.5 * w_odo * dt
        self.odom = Pose2D(o.x + v_odo * dt * math.cos(mid_o), o.y + v_odo * dt * math.sin(mid_o),
                           wrap_angle(o.yaw + w_odo * dt))

    def bump(self, pose: Pose2D, odom: Pose2D) -> None:
        """Undo the last step (back to ``pose``/``odom``) and stop: the bumper hit something."""
        self.pose, self.odom = pose, odom
        self.linear = self.angular = 0.0

    def slam(self, rng: np.random.Generator) -> Pose2D:
        """The true pose plus SLAM noise."""
        s = self.settings
        nx, ny, nyaw = rng.standard_normal(3)
        return Pose2D(self.pose.x + s.slam_sigma_xy * nx, self.pose.y + s.slam_sigma_xy * ny,
                      wrap_angle(self.pose.yaw + s.slam_sigma_yaw * nyaw))
