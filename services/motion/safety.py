"""The obstacle limiter: no command drives the base into anything but the target (pure, no I/O).

    limiter = ObstacleLimiter(SafetySettings())
    out = limiter.limit(linear, angular, points, target)   # points: (N, 2) obstacles in base_link

The base is a disc of ``robot_radius_m``. For a command (v, w) the limiter follows the arc the
base would drive and finds the *free distance*: how far its centre can travel before an obstacle
point lies in the swept band (``robot_radius_m + side_margin_m`` either side of the arc) less than
``stop_distance_m`` ahead of its front edge. The forward speed is then capped to the speed from
which the base, braking at ``decel_mps2`` after ``reaction_s``, stops within that distance
(``services.motion.controller.braking_speed``): so it never comes closer than
``stop_distance_m`` (default 0.4 m, edge to obstacle) to anything in its path. Beside its path it
passes at ``side_margin_m`` (0.1 m: a doorway is not an obstacle ahead).

When the straight path to her is blocked (something lies in it within ``detour_free_m``, or before
her, while she is farther than ``clear_of_her_m`` and within ``detour_max_bearing_rad`` of straight
ahead), the limiter looks for the heading nearest to
her bearing, at most ``max_detour_rad`` off it (so she stays in view), whose straight path is free
as far; the base turns in place towards it and drives along it once it points within
``drive_within_rad`` of it. With no such heading it stands (and may still turn towards her: a
round base turning in place sweeps nothing new). Reversing is never limited (nothing is seen
behind; the controller reverses only slowly, from a person who came too close).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from services.motion.controller import braking_speed
from shared.geometry import PlanarPoint


class SafetySettings(BaseModel):
    """The obstacle limiter's distances and its detour search."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(
        default=True,
        description="limit commands by the obstacles seen in the depth image (issue 19: off, bystander_at_the_turn "
                    "drove into a man, 3-6 bumps, ~10 s of contact). On by default since session 11: with the drive "
                    "to where she was last seen, tests/closed_loop's three scenarios, the crossing test and "
                    "tests/services/motion pass with it on (docs/closed_loop.md, session 11); false: nothing is "
                    "limited (a base with its own obstacle stop)")
    stop_distance_m: float = Field(
        default=0.4, ge=0.0, description="the base stops at least this far (edge to obstacle) short of anything, m")
    robot_radius_m: float = Field(default=0.25, gt=0.0, description="the base's radius (the simulated one's), m")
    side_margin_m: float = Field(
        default=0.1, ge=0.0,
        description="clearance beside the path (a centred base passes a 1.2 m doorway with 0.25 m to spare), m")
    decel_mps2: float = Field(default=1.0, gt=0.0, description="the braking the base manages, m/s^2")
    reaction_s: float = Field(default=0.15, ge=0.0, description="command to braking, s")
    horizon_m: float = Field(default=3.0, gt=0.0, description="the path is checked this far ahead, m")
    clear_of_her_m: float = Field(
        default=1.0, gt=0.0, description="farther than this from her, a blocked path makes the base detour, m")
    max_detour_rad: float = Field(default=0.45, ge=0.0, description="a detour heading at most this far off hers")
    detour_max_bearing_rad: float = Field(
        default=0.3, ge=0.0,
        description="a detour only while she is this close to straight ahead (half the field of view is 0.51 "
                    "rad); farther to the side the command is only slowed or stopped, its turn towards her kept. "
                    "Why: in distractor the detour at the door frame steered by a heading 0.45 rad off hers "
                    "(+0.1 rad/s) while she walked out of the left of the image, and she came back out of view "
                    "(tests/closed_loop, 4 of 4 runs with the limiter on, sessions 10-11), rad")
    detour_free_m: float = Field(default=1.0, gt=0.0, description="a detour heading's path is free this far, m")
    drive_within_rad: float = Field(default=0.15, gt=0.0, description="drive along the detour once this close")
    turn_gain: float = Field(default=2.0, gt=0.0, description="turn rate per rad towards the detour heading")
    max_angular_rps: float = Field(default=2.0, gt=0.0, description="turn rate limit, rad/s")


@dataclass(frozen=True)
class Limited:
    """The command after the limiter, and what it did."""

    linear: float
    angular: float
    free_m: float
    """free distance along the commanded arc (``horizon_m`` when nothing is in the way)"""
    action: str
    """``clear``, ``slowed``, ``detour`` or ``blocked``"""


def free_distance(points: np.ndarray, linear: float, angular: float, settings: SafetySettings) -> float:
    """How far the base's centre may travel along the arc of (linear, angular) before an
    obstacle is ``stop_distance_m`` from its front edge (``horizon_m`` at most, 0 at least)."""
    s = settings
    if len(points) == 0 or linear <= 0.0:
        return s.horizon_m
    half_band = s.robot_radius_m + s.side_margin_m
    x, y = points[:, 0], points[:, 1]
    curvature = angular / linear
    if abs(curvature) < 1e-3:
        along, across = x, np.abs(y)
    else:
        radius = 1.0 / curvature                      # signed: centre of the turn at (0, radius)
        rho = np.hypot(x, y - radius)
        across = np.abs(rho - abs(radius))
        angle = np.arctan2(x, np.sign(radius) * (radius - y))   # swept angle to the point, from the base
        along = np.where(angle >= 0, angle, angle + 2 * math.pi) * abs(radius)
    in_band = (across < half_band) & (along > 0) & (along < s.horizon_m + s.robot_radius_m + s.stop_distance_m)
    if not in_band.any():
        return s.horizon_m
    # the front edge reaches a point at lateral offset a when the centre is sqrt(r^2 - a^2) short of it
    reach = np.sqrt(np.maximum(s.robot_radius_m ** 2 - across[in_band] ** 2, 0.0))
    return float(np.clip(np.min(along[in_band] - reach) - s.stop_distance_m, 0.0, s.horizon_m))


class ObstacleLimiter:
    def __init__(self, settings: SafetySettings) -> None:
        self.settings = settings

    def limit(self, linear: float, angular: float, points: np.ndarray,
              target: PlanarPoint | None) -> Limited:
        """The command (linear, angular) made safe among ``points`` ((N, 2) base_link); ``target``:
        her floor position (for the detour), None when unknown."""
        s = self.settings
        if not s.enabled or linear <= 0.0:
            return Limited(linear, angular, s.horizon_m, "clear")
        reach = s.horizon_m + s.robot_radius_m + s.stop_distance_m + s.side_margin_m
        points = points[np.abs(points).max(axis=1) < reach] if len(points) else points
        free = free_distance(points, linear, angular, s)
        cap = min(linear, braking_speed(free, s.decel_mps2, s.reaction_s) if free > 0 else 0.0)
        need = self._clear_run(target)
        if need is not None and abs(target.bearing) > s.detour_max_bearing_rad:  # type: ignore[union-attr]
            need = None          # at the side of the image: a detour would turn the camera away from her
        if need is None or self.straight_free(points, target.bearing) >= need:  # type: ignore[union-attr]
            return Limited(cap, angular, free, "clear" if cap == linear else ("slowed" if cap > 0 else "blocked"))
        heading = self.detour_heading(points, target.bearing, need)  # type: ignore[union-attr]
        if heading is None:
            return Limited(cap, angular, free, "slowed" if cap > 0 else "blocked")
        turn = float(np.clip(s.turn_gain * heading, -s.max_angular_rps, s.max_angular_rps))
        if abs(heading) > s.drive_within_rad:
            return Limited(0.0, turn, free, "detour")       # turn in place first
        along = free_distance(points, linear, turn, s)
        speed = min(linear, braking_speed(along, s.decel_mps2, s.reaction_s) if along > 0 else 0.0)
        return Limited(speed, turn, along, "detour")

    def _clear_run(self, target: PlanarPoint | None) -> float | None:
        """How far the straight path towards her must be free (None: no detour for her)."""
        s = self.settings
        if target is None or target.distance <= s.clear_of_her_m:
            return None
        return min(s.detour_free_m, target.distance - s.robot_radius_m - s.stop_distance_m)

    def straight_free(self, points: np.ndarray, heading: float) -> float:
        """The free distance of a straight drive towards ``heading`` (rad, base frame) among ``points``."""
        c, n = math.cos(heading), math.sin(heading)
        rotated = np.column_stack((c * points[:, 0] + n * points[:, 1], -n * points[:, 0] + c * points[:, 1]))
        return free_distance(rotated, 1.0, 0.0, self.settings)

    def detour_heading(self, points: np.ndarray, bearing: float, need_m: float) -> float | None:
        """The heading (rad, base frame) nearest to ``bearing`` whose straight path is free for
        ``need_m``, at most ``max_detour_rad`` off it; None when there is none."""
        s = self.settings
        offsets = np.linspace(0.0, s.max_detour_rad, max(2, int(s.max_detour_rad / 0.05) + 1))
        for offset in offsets[1:]:
            for side in (1.0, -1.0):
                heading = bearing + side * offset
                if self.straight_free(points, heading) >= need_m:
                    return float(heading)
        return None
