"""Search after a loss: turn in place towards where she walked out of the image (pure, no I/O).

    search = Search(SearchSettings(enabled=True))
    search.seen(position, radial_speed, bearing_rate, at_s, pose, depth_m)   # every credible track
    search.lost(depth_m, at_s)                                              # every track at PL >= 1
    turn = search.turn(now_s, pose, dt)                                     # stopped at PL 2: rad/s or None

Its input is what motion already has: the last credible track's position in ``base_link``, the
controller's estimates of her radial speed and bearing rate at that moment
(``services.motion.estimators``) and the base pose dead-reckoned from the commands sent
(``services.motion.obstacles.Pose``). No ground truth, no map.

From these it predicts where she is: her last position moved on at her last velocity for at most
``horizon_s`` (a person rarely walks straight on for long once out of sight, and an old guess is
a wild one). The robot turns in place (linear exactly 0) towards that bearing, at most
``max_angular_rps``, until the predicted bearing is within ``facing_rad`` of straight ahead or for
``time_limit_s`` at most, stands looking for ``dwell_s``, then turns back to the heading where it
stopped (people are most often found where they vanished, and re-id watches that spot) and
stands. A credible track at any moment ends it (normal following takes over). One search per
loss: once over, it stands until she is seen again.

When it searches (the caller, ``services.motion.core``, checks the first three): only when the
controller has *stopped* (a zero command went out) because the newest track has PL 2 (lost for
long: not at a brief PL 1, never on a stale track or a dead tracker, never on a fault), and only
if she was *lost at the side of the image*: her last credible bearing at least ``edge_rad`` off
the axis (part of her body out of the image) and the predicted bearing no nearer the axis than
that, and not *hidden*: no lost track soon after the loss (``occluder_window_s``) measured a depth
nearer than hers in her box (something came between). A person lost in the middle of the image,
or behind something that swept into her box at its side, was hidden there (a door frame, a
pillar, another person); turning in place cannot look past an occluder, and it would turn the
camera away from where she reappears (``long_disappearance`` and ``distractor``: she comes back
into the doorway where she vanished, and re-id needs her face in the image; in ``distractor``
a search without the depth rule turned the robot to the wall and lost her for good).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from services.motion.obstacles import Pose
from shared.geometry import PlanarPoint, wrap_angle


class SearchSettings(BaseModel):
    """The turn in place after a loss at the side of the image."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(
        default=False,
        description="after a stop at PL 2 with her lost at the side of the image, turn in place towards her "
                    "predicted bearing (issue 19: at PL >= 1 motion stood still and nothing searched); false: "
                    "stand. Off by default: in five scenarios (seed 1, session 10) it never acted, and a 2-D "
                    "sight-line check found no spell out of view that a turn could have ended; a default that "
                    "moves the robot at PL 2 needs evidence across the whole set")
    max_angular_rps: float = Field(
        default=0.8, gt=0.0, le=2.0,
        description="turn rate cap of the search, rad/s: slow enough for the tracker and re-id to see a sharp "
                    "image (the following law turns at up to 2 rad/s)")
    angular_accel_rps2: float = Field(default=4.0, gt=0.0, description="turn-rate change limit, rad/s^2")
    turn_gain: float = Field(default=2.0, gt=0.0, description="turn rate per rad of predicted bearing, 1/s")
    edge_rad: float = Field(
        default=0.3, ge=0.0,
        description="her last credible bearing at least this far off the axis counts as lost at the side of the "
                    "image (half the field of view is 0.51 rad; a body 0.5 m wide at 1.2 m spans +-0.2 rad), rad")
    facing_rad: float = Field(
        default=0.15, gt=0.0, description="the search turn stops once the predicted bearing is this close, rad")
    horizon_s: float = Field(
        default=1.0, ge=0.0, description="her last velocity carries her on for at most this long, s")
    time_limit_s: float = Field(default=3.0, gt=0.0, description="the turn towards her stops after this long, s")
    dwell_s: float = Field(
        default=1.5, ge=0.0,
        description="then it stands looking this long before it turns back to the heading where it lost her "
                    "(people are most often found where they vanished: distractor, long_disappearance), s")
    occluder_margin_m: float = Field(
        default=0.1, ge=0.0,
        description="a lost track's depth this much nearer than the previous track's (a jump between consecutive "
                    "tracks) marks the loss as hidden behind something (distractor, session 10: the door frame swept "
                    "into her box, 0.73 -> 0.56 m; walking out of the image her depth fell 1.00 -> 0.88 m over 3 "
                    "tracks, by at most 0.05 m a track), m")
    occluder_window_s: float = Field(
        default=0.5, gt=0.0, description="lost tracks this soon after the last credible one are checked for it, s")


@dataclass(frozen=True)
class LastSeen:
    """Her last credible position and velocity, in the dead-reckoned frame."""

    x: float
    y: float
    vx: float
    vy: float
    at_s: float
    depth_m: float
    lost_at_edge: bool


class Search:
    """One search per loss; :meth:`seen` on every credible track re-arms it."""

    def __init__(self, settings: SearchSettings) -> None:
        self.settings = settings
        self._last: LastSeen | None = None
        self._started_s: float | None = None
        self._over = False
        self._occluded = False
        self._prev_depth = -1.0
        self._angular = 0.0
        self._phase = "look"
        self._phase_s = 0.0
        self._home_yaw = 0.0

    def lost(self, depth_m: float, at_s: float) -> None:
        """A track that is not credible (PL >= 1): soon after the loss, a depth that *jumps* nearer
        than the previous track's means something came between (she is hidden, not out of the
        image). Her own depth changes gradually, and falls as she walks out of the side of the
        image (depth is range times the cosine of her bearing)."""
        last, s = self._last, self.settings
        if last is not None and 0.0 < depth_m < self._prev_depth - s.occluder_margin_m \
                and at_s - last.at_s <= s.occluder_window_s:
            self._occluded = True
        if depth_m > 0.0:
            self._prev_depth = depth_m

    @property
    def active(self) -> bool:
        return self._started_s is not None and not self._over

    def seen(self, position: PlanarPoint, radial_speed: float, bearing_rate: float, at_s: float,
             pose: Pose, depth_m: float) -> None:
        """A credible track of her at ``position`` (base_link, ``depth_m`` its depth) with the
        controller's estimates; ``pose``: the dead-reckoned base pose at that moment."""
        b = position.bearing
        tangential = bearing_rate * position.distance
        vx = radial_speed * math.cos(b) - tangential * math.sin(b)
        vy = radial_speed * math.sin(b) + tangential * math.cos(b)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        self._last = LastSeen(pose.x + c * position.x - s * position.y, pose.y + s * position.x + c * position.y,
                              c * vx - s * vy, s * vx + c * vy, at_s, depth_m, abs(b) >= self.settings.edge_rad)
        self._occluded = False
        self._prev_depth = depth_m
        self._started_s = None
        self._over = False
        self._angular = 0.0

    def predicted_bearing(self, now_s: float, pose: Pose) -> float | None:
        """Her predicted bearing from the base at ``pose`` (None: never seen)."""
        last = self._last
        if last is None:
            return None
        ahead = min(max(now_s - last.at_s, 0.0), self.settings.horizon_s)
        dx, dy = last.x + last.vx * ahead - pose.x, last.y + last.vy * ahead - pose.y
        return wrap_angle(math.atan2(dy, dx) - pose.yaw)

    def turn(self, now_s: float, pose: Pose, dt: float) -> float | None:
        """The search's turn rate at ``now_s`` (the caller found the base stopped at PL 2), or None
        when there is nothing (more) to search: the caller then stands."""
        s = self.settings
        last = self._last
        if not s.enabled or last is None or self._over:
            return None
        bearing = self.predicted_bearing(now_s, pose)
        assert bearing is not None
        if self._started_s is None:
            if not last.lost_at_edge or self._occluded or abs(bearing) < s.edge_rad:
                self._over = True          # hidden (in the view or behind something), or predicted back: stand
                return None
            self._started_s, self._home_yaw, self._phase = now_s, pose.yaw, "look"
        if self._phase == "look" and (abs(bearing) <= s.facing_rad or now_s - self._started_s >= s.time_limit_s):
            self._phase, self._phase_s = "dwell", now_s
        if self._phase == "dwell" and now_s - self._phase_s >= s.dwell_s:
            self._phase = "back"
        if self._phase == "look":
            error = bearing
        elif self._phase == "dwell":
            error = 0.0
        else:
            error = wrap_angle(self._home_yaw - pose.yaw)
            if abs(error) <= s.facing_rad:
                self._over = True
                return None
        want = 0.0 if self._phase == "dwell" else max(-s.max_angular_rps, min(s.max_angular_rps, s.turn_gain * error))
        step = s.angular_accel_rps2 * dt
        self._angular += max(-step, min(step, want - self._angular))
        return self._angular
