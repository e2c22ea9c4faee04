"""Is a message physically plausible? Typed checks every consumer runs at its boundary.

The schemas (``shared.schemas``) say what a message *is*; these checks say whether what it claims
can be true of this robot: a box inside the image and big enough to track, a track whose centre
is in the image and whose depth the sensor can measure, a finite pose within the map's bounds, a
velocity within the base's limits. Each check returns None or an :class:`Implausible` naming the
*kind* of fault (a short stable label such as ``box-too-small``), so the consumer can count it
per kind (:class:`Rejections`) and show it in ``Health``.

    rejections = Rejections(rt.counters, log)
    problem = check_box(init.box, image_size, limits)
    if problem is not None:
        rejections.reject(problem, what="init from reid")

Pure except for :class:`Rejections`, which logs.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from shared.runtime import Counters
from shared.schemas import Box, RobotPose, TargetPose, TargetTrack, VelocityCommand

ImageSize = tuple[int, int]
"""(width, height) in pixels."""


@dataclass(frozen=True)
class Implausible:
    """Why a message was refused: a stable ``kind`` (counted) and a human ``detail`` (logged)."""

    kind: str
    detail: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.detail}"


class BoxLimits(BaseModel):
    """What an image box must satisfy to start tracking from it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_size_px: float = Field(
        default=8.0, gt=0.0, description="a box narrower or lower than this (inside the image) is refused, px")
    min_inside_fraction: float = Field(
        default=0.5, gt=0.0, le=1.0, description="share of the box's area that must lie inside the image")


class TrackLimits(BaseModel):
    """What a tracker result must satisfy for motion and pose to act on it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    depth_range_m: tuple[float, float] = Field(
        default=(0.1, 12.0), description="depths the sensor can measure, m (-1 means 'no depth' and is allowed)")
    image_margin_px: float = Field(
        default=0.5, ge=0.0, description="a track's centre may lie this far outside the image, px")

    @model_validator(mode="after")
    def _ordered(self) -> TrackLimits:
        low, high = self.depth_range_m
        if not 0.0 <= low < high:
            raise ValueError(f"depth_range_m must be 0 <= min < max, got {self.depth_range_m}")
        return self


class PoseLimits(BaseModel):
    """Bounds of a robot or person pose."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_abs_xy_m: float = Field(
        default=10_000.0, gt=0.0, description="|x| and |y| beyond this (in the map or odom frame) are refused, m")
    max_abs_yaw_rad: float = Field(
        default=100.0, gt=0.0, description="|yaw| beyond this is refused (unwrapped yaw is allowed up to it), rad")


class CommandLimits(BaseModel):
    """The base's velocity envelope: a command outside it is refused, not clipped."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_linear_mps: float = Field(default=1.2, gt=0.0, description="forward speed limit, m/s")
    max_reverse_mps: float = Field(default=1.2, ge=0.0, description="backward speed limit (positive), m/s")
    max_angular_rps: float = Field(default=2.0, gt=0.0, description="turn-rate limit, rad/s")
    tolerance: float = Field(default=1e-6, ge=0.0, description="rounding slack on the limits")


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def check_box(box: Box, image: ImageSize, limits: BoxLimits) -> Implausible | None:
    """A box to start tracking from: enough of it inside the image, and not tiny there."""
    width, height = image
    x0, y0, x1, y1 = box.x, box.y, box.x + box.w, box.y + box.h
    if not _finite(x1, y1):
        return Implausible("box-huge", f"box {box} overflows")
    inside_w = min(x1, width) - max(x0, 0.0)
    inside_h = min(y1, height) - max(y0, 0.0)
    if inside_w <= 0.0 or inside_h <= 0.0:
        return Implausible("box-off-image", f"box {_fmt(box)} lies outside the {width}x{height} image")
    if inside_w < limits.min_size_px or inside_h < limits.min_size_px:
        return Implausible("box-too-small", f"box {_fmt(box)} is {inside_w:.3g}x{inside_h:.3g} px in the image, "
                                            f"below the minimum {limits.min_size_px:g} px")
    if inside_w * inside_h < limits.min_inside_fraction * box.w * box.h:
        return Implausible("box-off-image", f"box {_fmt(box)} lies mostly outside the {width}x{height} image")
    return None


def check_track(track: TargetTrack, image: ImageSize, limits: TrackLimits) -> Implausible | None:
    """A tracker result: finite, centre inside the image, depth within the sensor range (or -1)."""
    u, v = track.center
    if not _finite(u, v, track.depth_m, track.psr, track.psr_aver):
        return Implausible("track-not-finite", f"track {track.seq}: centre ({u}, {v}), depth {track.depth_m}, "
                                               f"PSR {track.psr}/{track.psr_aver}")
    width, height = image
    margin = limits.image_margin_px
    if not (-margin <= u <= width + margin and -margin <= v <= height + margin):
        return Implausible("track-off-image", f"track {track.seq}: centre ({u:.4g}, {v:.4g}) outside the "
                                              f"{width}x{height} image")
    low, high = limits.depth_range_m
    if track.depth_m != -1.0 and not low <= track.depth_m <= high:
        return Implausible("track-depth-out-of-range", f"track {track.seq}: depth {track.depth_m:.4g} m outside "
                                                       f"[{low:g}, {high:g}] m")
    return None


def check_pose(pose: RobotPose, limits: PoseLimits) -> Implausible | None:
    """A robot pose: finite position, yaw and covariance, within the bounds."""
    if not _finite(pose.x, pose.y, pose.yaw, *pose.covariance):
        return Implausible("pose-not-finite", f"pose {pose.seq} ({pose.source}): ({pose.x}, {pose.y}, {pose.yaw})")
    if max(abs(pose.x), abs(pose.y)) > limits.max_abs_xy_m or abs(pose.yaw) > limits.max_abs_yaw_rad:
        return Implausible("pose-out-of-bounds", f"pose {pose.seq} ({pose.source}): ({pose.x:.4g}, {pose.y:.4g}, "
                                                 f"{pose.yaw:.4g}) beyond {limits.max_abs_xy_m:g} m")
    return None


def check_target_pose(pose: TargetPose, limits: PoseLimits) -> Implausible | None:
    """The person's pose before it is published: finite and within the bounds."""
    values = (pose.robot_x, pose.robot_y, pose.map_x, pose.map_y)
    if not _finite(*values):
        return Implausible("pose-not-finite", f"target pose {pose.seq}: {values}")
    if max(abs(v) for v in values) > limits.max_abs_xy_m:
        return Implausible("pose-out-of-bounds", f"target pose {pose.seq}: {values} beyond {limits.max_abs_xy_m:g} m")
    return None


def check_command(linear: float, angular: float, limits: CommandLimits) -> Implausible | None:
    """A velocity: finite and inside the base's envelope."""
    if not _finite(linear, angular):
        return Implausible("command-not-finite", f"({linear}, {angular})")
    slack = limits.tolerance
    if not (-limits.max_reverse_mps - slack <= linear <= limits.max_linear_mps + slack) \
            or abs(angular) > limits.max_angular_rps + slack:
        return Implausible("command-over-limit", f"({linear:.4g} m/s, {angular:.4g} rad/s) outside "
                                                 f"[-{limits.max_reverse_mps:g}, {limits.max_linear_mps:g}] m/s, "
                                                 f"±{limits.max_angular_rps:g} rad/s")
    return None


def check_velocity(command: VelocityCommand, limits: CommandLimits) -> Implausible | None:
    return check_command(command.linear, command.angular, limits)


def _fmt(box: Box) -> str:
    return f"({box.x:.4g}, {box.y:.4g}, {box.w:.4g}, {box.h:.4g})"


class Rejections:
    """Counts refused messages per kind into ``counters`` and logs them without flooding the log.

    The first rejection of each kind is logged at once; later ones of the same kind at most
    once per ``period`` s, saying how many were suppressed meanwhile. ``counters.rejected`` is
    the total and ``counters.rejected_kinds`` the split that ``Health.detail`` reports.
    """

    def __init__(self, counters: Counters | None, logger: logging.Logger, period: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.counters = counters if counters is not None else Counters()
        self._log = logger
        self.period = period
        self._clock = clock
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._lock = threading.Lock()

    def reject(self, problem: Implausible, what: str = "message") -> None:
        now = self._clock()
        with self._lock:
            self.counters.rejected += 1
            self.counters.rejected_kinds[problem.kind] += 1
            last = self._last.get(problem.kind)
            if last is not None and now - last < self.period:
                self._suppressed[problem.kind] = self._suppressed.get(problem.kind, 0) + 1
                return
            self._last[problem.kind] = now
            suppressed = self._suppressed.pop(problem.kind, 0)
        more = f" ({suppressed} more like it since)" if suppressed else ""
        self._log.warning("%s refused: %s%s", what, problem, more)

    def count(self, kind: str) -> int:
        return self.counters.rejected_kinds[kind]
