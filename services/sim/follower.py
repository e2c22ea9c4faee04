"""The open-loop driver: a follower that knows the truth, for deterministic recordings.

It follows the target's trail (breadcrumbs) so it goes through doorways instead of cutting
corners, keeps ``follow_distance_m``, never drives farther than ``leash_m`` from where it
started, and, like the real system (PL >= 1 -> stop), stands still
whenever the target was not visible enough in the previous frame.

With ``pursuit`` it drives instead with the motion service's own controller
(``services.motion.controller.FollowController``, default gains, fed the target's true position):
straight at the target, no trail, no leash. Scenarios whose story depends on where a following
robot ends up use it, so their open-loop runs (recordings, unit tests) show the closed-loop story.
"""

from __future__ import annotations

import math
from collections import deque

from services.motion.controller import ControllerSettings, FollowController, Observation
from services.sim.groundtruth import bearing_and_range
from services.sim.robot import Pose2D
from shared.geometry import PlanarPoint, map_to_robot

BREADCRUMB_SPACING_M = 0.15
REACHED_M = 0.35
MIN_VISIBLE = 0.35
PURSUIT_MIN_VISIBLE = 0.8
"""Pursuit stops at a partly hidden target: closed loop the tracker loses credibility (PL >= 1)
while the target slips behind a door frame, before it is half hidden."""
PURSUIT_REACQUIRE_S = 0.8
"""Pursuit waits this long with the target back in view (closed loop: enrolment or
re-identification, then a new track) before it drives again, s."""


class TruthFollower:
    """Turns truth into (linear, angular) commands."""

    def __init__(self, follow_distance_m: float, max_speed: float, home: tuple[float, float],
                 leash_m: float, pursuit: bool = False) -> None:
        self.follow_distance_m = follow_distance_m
        self.max_speed = max_speed
        self.home = home
        self.leash_m = leash_m
        self.trail: deque[tuple[float, float]] = deque()
        self._controller = FollowController(ControllerSettings(
            follow_distance_m=follow_distance_m, max_linear_mps=max_speed)) if pursuit else None
        self._time_s = 0.0
        self._in_view_since: float | None = None

    def observe_target(self, x: float, y: float, time_s: float) -> None:
        if not self.trail or math.dist(self.trail[-1], (x, y)) >= BREADCRUMB_SPACING_M:
            self.trail.append((x, y))
        self._time_s = time_s

    def _pursue(self, controller: FollowController, robot: Pose2D, target_xy: tuple[float, float],
                in_view: bool) -> tuple[float, float]:
        """The motion controller on the true position; credible (PL 0) only once the target has
        been in view for ``PURSUIT_REACQUIRE_S``."""
        now = self._time_s
        if not in_view:
            self._in_view_since = None
        elif self._in_view_since is None:
            self._in_view_since = now
        credible = self._in_view_since is not None and now - self._in_view_since >= PURSUIT_REACQUIRE_S
        position = map_to_robot(PlanarPoint(*target_xy), robot.x, robot.y, robot.yaw)
        controller.observe(Observation(round(now * 1e9), now, 0 if credible else 1, 0, position))
        out = controller.step(now)
        return out.linear, out.angular

    def command(self, robot: Pose2D, target_xy: tuple[float, float],
                visible_fraction: float) -> tuple[float, float]:
        """(linear, angular) towards the target seen with ``visible_fraction`` last frame."""
        if self._controller is not None:
            return self._pursue(self._controller, robot, target_xy, visible_fraction >= PURSUIT_MIN_VISIBLE)
        if visible_fraction < MIN_VISIBLE:
            return 0.0, 0.0
        bearing_t, range_t = bearing_and_range(robot.x, robot.y, robot.yaw, *target_xy)
        while len(self.trail) > 1 and math.dist(self.trail[0], (robot.x, robot.y)) < REACHED_M:
            self.trail.popleft()
        if range_t <= self.follow_distance_m or not self.trail:
            return 0.0, max(-1.5, min(1.5, 2.0 * bearing_t))
        if abs(bearing_t) > 0.45:   # turn towards the target first, keep it in view
            return 0.0, max(-1.5, min(1.5, 2.5 * bearing_t))
        carrot = self.trail[0]
        bearing_c, _ = bearing_and_range(robot.x, robot.y, robot.yaw, *carrot)
        # Steer along the trail, but never so far off the target that it leaves the view.
        steer = max(bearing_t - 0.4, min(bearing_t + 0.4, bearing_c))
        speed = min(self.max_speed, 0.8 * (range_t - self.follow_distance_m))
        speed *= max(0.0, math.cos(bearing_c))
        ahead = (robot.x + 0.3 * math.cos(robot.yaw), robot.y + 0.3 * math.sin(robot.yaw))
        if math.dist(ahead, self.home) > self.leash_m:   # stay in the scenario's robot area
            speed = 0.0
        if speed < 0.15:   # (nearly) there: just keep the target centred
            return speed, max(-1.5, min(1.5, 2.5 * bearing_t))
        return speed, max(-1.5, min(1.5, 2.5 * steer))
