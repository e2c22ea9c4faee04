"""The follow controller: target position in ``base_link`` -> (linear, angular) velocity.

Pure and clock-free: the caller passes host monotonic times (``received_s`` of each observation
and ``now_s`` of each step), so tests drive it with scripted times.

Control law (see docs/following.md):

* distance error ``e = d - follow_distance`` and heading error ``b = atan2(y, x)``;
* ``v = feedforward + closing(e)`` (``e`` measured from the edge of the distance dead band), with
  ``closing(e) = min(k_lin |e|, brake(|e|))`` signed as ``e``, ``brake`` the fastest speed from
  which the base, braking at ``decel`` after ``reaction``, still stops within ``|e|``: the
  fastest approach that can still brake to the follow distance, linear close to it; the
  feedforward is the person's smoothed radial speed (range rate from consecutive tracks plus the
  robot's own speed along the bearing; quick to fall, slow to rise), which removes the lag error
  of a pure P law when the person walks steadily; ``v`` is scaled by ``max(0, cos b)`` so the
  robot turns before it drives;
* ``w = k_ang * b + turn_feedforward`` (the P term zeroed inside the heading dead band): the
  person's bearing rate, fed forward while it carries her towards the image edge;
* two stopping-distance caps, ``v*reaction + v^2 / (2*decel) <= gap``: with
  ``gap = d - min_distance + u^2 / (2*person_stop_decel)`` (``u`` her estimated speed away from
  the robot) a base braking at ``decel`` after ``reaction`` s halts ``min_distance`` short of her
  when she stops the way walking people do; with ``gap = d - margin`` it stops ``margin`` short
  of her even if she stops dead, in no time (``margin``: ``min_distance`` while she walks away at
  up to 1.0 m/s, falling to ``contact_distance`` at 1.2 m/s);
* speed limits, then acceleration limits (``accel`` when speeding up, ``decel`` when slowing
  while following, ``brake`` when stopping).

Safety: motion only while the newest observation is credible (PL = 0, a valid position) and
fresh (received less than ``stale_after_s`` ago). Otherwise both speeds ramp to zero at the
brake limits (a smooth but short stop) with the reason ``stopped-lost`` or ``stopped-stale``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.motion.estimators import PersonMotion
from shared.geometry import PlanarPoint
from shared.schemas import PersonLost, StopReason


class ControllerSettings(BaseModel):
    """Gains, limits and safety timing of the follow controller."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    follow_distance_m: float = Field(default=1.2, gt=0.3, description="distance kept to the person, m")
    distance_dead_band_m: float = Field(default=0.05, ge=0.0, description="|distance error| ignored below this, m")
    heading_dead_band_rad: float = Field(default=0.04, ge=0.0, description="|bearing| ignored below this, rad")
    linear_gain: float = Field(
        default=2.5, gt=0.0,
        description="m/s of forward speed per m of distance error near the follow distance "
                    "(farther, the braking-limited branch takes over)")
    angular_gain: float = Field(default=2.0, gt=0.0, description="rad/s of turn rate per rad of bearing")
    feedforward_gain: float = Field(
        default=1.0, ge=0.0, le=1.5, description="share of the person's radial speed fed forward (0 = pure P)")
    feedforward_tau_s: float = Field(
        default=0.4, gt=0.0,
        description="smoothing time constant of the radial speed estimate while the person speeds up, s")
    feedforward_fall_tau_s: float = Field(
        default=0.1, gt=0.0,
        description="smoothing time constant while the person slows down "
                    "(a person can stop within a step; a slow estimate drives the robot on into them), s")
    max_linear_mps: float = Field(
        default=1.2, gt=0.0, description="forward speed limit (the simulated base's; set a real base's own), m/s")
    max_reverse_mps: float = Field(
        default=0.25, ge=0.0,
        description="backward speed limit when the person comes too close (0: never reverse), m/s")
    max_angular_rps: float = Field(default=2.0, gt=0.0, description="turn rate limit (the simulated base's), rad/s")
    turn_feedforward_gain: float = Field(
        default=1.0, ge=0.0, le=1.5,
        description="share of the person's bearing rate fed forward to the turn rate "
                    "while she heads out of the image (0 = pure P)")
    turn_feedforward_tau_s: float = Field(
        default=0.15, gt=0.0, description="smoothing time constant of the bearing rate estimate, s")
    turn_feedforward_edge_rad: tuple[float, float] = Field(
        default=(0.1, 0.3),
        description="|bearing| at which the turn feed-forward starts and reaches its full gain "
                    "(centred: the P law alone), rad")
    linear_accel_mps2: float = Field(default=1.0, gt=0.0, description="speeding-up limit while following, m/s^2")
    linear_decel_mps2: float = Field(
        default=1.0, gt=0.0,
        description="slowing-down limit while following, and the braking the base is assumed to manage, m/s^2")
    reaction_time_s: float = Field(
        default=0.15, ge=0.0,
        description="delay from a person stopping to the base braking: frame-to-command p99 (~60 ms measured) "
                    "+ a frame to see it + a base tick; add the camera's own latency on a real robot, s")
    min_distance_m: float = Field(
        default=0.7, gt=0.0,
        description="forward speed is capped so that braking at linear_decel stops this far from the person "
                    "when she stops at person_stop_decel, m")
    person_stop_decel_mps2: float = Field(
        default=2.5, gt=0.0,
        description="how hard a walking person is assumed to stop (one step from 1.2 m/s: ~2.5 m/s^2); her "
                    "braking distance at her estimated speed is credited to the min_distance cap, m/s^2")
    contact_distance_m: float = Field(
        default=0.55, gt=0.0,
        description="forward speed is capped so that braking at linear_decel stops this far from the person "
                    "(centre to body axis; 0.5 m is touching in the simulator) even if she stops dead, while "
                    "she walks away at contact_speeds_mps[1] or faster, m")
    dead_stop_decel_mps2: float = Field(
        default=5.0, gt=0.0,
        description="the hardest a person walking away faster than contact_speeds_mps[0] is assumed to stop (half "
                    "a step from 1.2 m/s, 0.14 m; no person stops in no time); her braking distance at that is "
                    "credited to the contact_distance cap, in the same share as contact_distance replaces "
                    "min_distance. Without it a 1 m/s^2 base cannot trail within 1.4 m at 1.1-1.2 m/s (it needs "
                    "0.55 + 0.18 + 0.72 m at 1.2 m/s); with it it holds 1.31-1.34 m there (issue 19), m/s^2")
    contact_speeds_mps: tuple[float, float] = Field(
        default=(1.0, 1.2),
        description="her speed away below which a dead stop must leave min_distance, and above which "
                    "contact_distance (linear in between): slower walkers squat and stop dead, and the "
                    "depth camera must still see them (indoor_route), m/s")
    angular_accel_rps2: float = Field(
        default=4.0, gt=0.0, description="turn-rate change limit while following, rad/s^2")
    brake_decel_mps2: float = Field(default=10.0, gt=0.0, description="slowing-down limit when stopping, m/s^2")
    angular_brake_rps2: float = Field(default=20.0, gt=0.0, description="turn-rate decay limit when stopping, rad/s^2")
    stale_after_s: float = Field(
        default=0.3, gt=0.0, description="newest track older than this (host receive time) -> stop, s")
    max_step_s: float = Field(default=0.1, gt=0.0, description="longest dt used for one acceleration step, s")
    max_feedforward_gap_s: float = Field(
        default=0.5, gt=0.0, description="tracks further apart (capture time) restart the speed estimate, s")

    @model_validator(mode="after")
    def _edges_in_order(self) -> ControllerSettings:
        start, full = self.turn_feedforward_edge_rad
        if not 0.0 <= start < full:
            raise ValueError(f"turn_feedforward_edge_rad must be 0 <= start < full, "
                             f"got {self.turn_feedforward_edge_rad}")
        return self


@dataclass(frozen=True)
class Observation:
    """What the controller knows about one tracker result."""

    stamp_ns: int
    received_s: float
    pl: PersonLost
    track_id: int
    position: PlanarPoint | None


@dataclass(frozen=True)
class ControlOutput:
    """One command: speeds, why, and the capture stamp of the newest track it is based on."""

    linear: float
    angular: float
    reason: StopReason
    source_stamp_ns: int


def _clip(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


def _ramp(current: float, target: float, up: float, down: float, dt: float) -> float:
    """Move ``current`` toward ``target`` by at most ``up*dt`` (|speed| growing) or ``down*dt``."""
    growing = abs(target) > abs(current) and (
        current == 0.0 or math.copysign(1.0, target) == math.copysign(1.0, current))
    limit = (up if growing else down) * dt
    return current + _clip(target - current, -limit, limit)


def braking_speed(gap_m: float, decel_mps2: float, reaction_s: float) -> float:
    """Fastest speed from which a base that brakes at ``decel_mps2`` after ``reaction_s`` s still
    stops within ``gap_m``: the root of ``v * reaction + v^2 / (2 decel) = gap``."""
    a_tau = decel_mps2 * reaction_s
    return math.sqrt(a_tau * a_tau + 2.0 * decel_mps2 * max(0.0, gap_m)) - a_tau


def closing_speed(error_m: float, gain: float, decel_mps2: float, reaction_s: float) -> float:
    """Speed that closes a distance error: ``gain * e`` near the goal, braking-limited far from it.

    The braking branch (:func:`braking_speed` of ``|e|``) is the fastest approach from which a base
    braking at ``decel_mps2`` after ``reaction_s`` still arrives at the follow distance without
    overshoot; the linear branch settles the rest with time constant ``1 / gain``. A pure P law
    with a gain low enough to be safe far away creeps over the last half metre.
    """
    magnitude = min(gain * abs(error_m), braking_speed(abs(error_m), decel_mps2, reaction_s))
    return math.copysign(magnitude, error_m)


class FollowController:
    """Stateful follow controller; call :meth:`observe` per track and :meth:`step` per command."""

    def __init__(self, settings: ControllerSettings) -> None:
        self.settings = settings
        self._latest: Observation | None = None
        self._person = PersonMotion(settings.max_feedforward_gap_s, settings.feedforward_tau_s,
                                    settings.feedforward_fall_tau_s, settings.turn_feedforward_tau_s)
        self._linear = 0.0
        self._angular = 0.0
        self._last_step_s: float | None = None

    @property
    def speeds(self) -> tuple[float, float]:
        return self._linear, self._angular

    @property
    def person_motion(self) -> tuple[float, float]:
        """Her smoothed radial speed (m/s) and bearing rate (rad/s), as of the newest credible track."""
        return self._person.radial_speed, self._person.bearing_rate

    def hold(self, linear: float, angular: float) -> None:
        """The speeds actually sent (after a safety limit): the next step ramps from these."""
        self._linear, self._angular = linear, angular

    def observe(self, obs: Observation) -> None:
        """Take a new tracker result; the newest received one is the one that counts.

        Capture stamps are not used to reorder (one tracker publishes in order, and a restarted
        source may restart its clock); they only time the radial speed estimate.
        """
        self._latest = obs
        if obs.pl == 0 and obs.position is not None:
            self._person.update(obs, self._linear, self._angular)
        else:
            self._person.reset()

    def stale_at(self) -> float | None:
        """Host time at which the newest observation goes stale (None without one)."""
        return None if self._latest is None else self._latest.received_s + self.settings.stale_after_s

    def desired(self, position: PlanarPoint) -> tuple[float, float, bool]:
        """Speed-limited (linear, angular) the law asks for at ``position`` (no accel limits),
        and whether a speed limit cut it."""
        s = self.settings
        error = position.distance - s.follow_distance_m
        # soft dead band: the error is measured from the band's edge, so the speed starts at zero
        error = math.copysign(max(0.0, abs(error) - s.distance_dead_band_m), error)
        bearing = position.bearing
        if abs(bearing) <= s.heading_dead_band_rad:
            bearing = 0.0
        feedforward = s.feedforward_gain * self._person.radial_speed
        linear = (feedforward + closing_speed(error, s.linear_gain, s.linear_decel_mps2, s.reaction_time_s)) \
            * max(0.0, math.cos(position.bearing))
        if error == 0.0 and abs(feedforward) < s.distance_dead_band_m:
            linear = 0.0
        away = max(0.0, self._person.radial_speed)
        comfort_gap = position.distance - s.min_distance_m + away * away / (2.0 * s.person_stop_decel_mps2)
        slow, fast = s.contact_speeds_mps
        share = _clip((away - slow) / max(fast - slow, 1e-9), 0.0, 1.0)
        dead_stop_margin = s.min_distance_m + share * (s.contact_distance_m - s.min_distance_m)
        dead_stop_gap = position.distance - dead_stop_margin + share * away * away / (2.0 * s.dead_stop_decel_mps2)
        stopping_cap = min(braking_speed(comfort_gap, s.linear_decel_mps2, s.reaction_time_s),
                           braking_speed(dead_stop_gap, s.linear_decel_mps2, s.reaction_time_s))
        linear = min(linear, stopping_cap)
        raw_angular = s.angular_gain * bearing + self.turn_feedforward(position.bearing)
        clipped_linear = _clip(linear, -s.max_reverse_mps, s.max_linear_mps)
        angular = _clip(raw_angular, -s.max_angular_rps, s.max_angular_rps)
        saturated = clipped_linear != linear or angular != raw_angular
        return clipped_linear, angular, saturated

    def turn_feedforward(self, bearing: float) -> float:
        """The person's bearing rate, fed forward while it carries her out of the image.

        Zero while she is near the image centre (``|bearing|`` below the first edge) or heading
        back towards it, full beyond the second edge: a person crossing the view close by
        (1.7 m/s at 0.9 m is ~1.9 rad/s) outruns the P law, but one walking round a corner near
        the centre must not swing the robot on after her (docs/closed_loop.md, finding 10).
        """
        s = self.settings
        rate = self._person.bearing_rate
        if rate * bearing <= 0.0:
            return 0.0
        start, full = s.turn_feedforward_edge_rad
        share = _clip((abs(bearing) - start) / (full - start), 0.0, 1.0)
        return s.turn_feedforward_gain * share * rate

    def step(self, now_s: float) -> ControlOutput:
        """The command for time ``now_s`` (host monotonic seconds)."""
        s = self.settings
        dt = 0.0 if self._last_step_s is None else _clip(now_s - self._last_step_s, 0.0, s.max_step_s)
        self._last_step_s = now_s
        obs = self._latest
        stamp = 0 if obs is None else obs.stamp_ns
        if obs is None or now_s - obs.received_s > s.stale_after_s:
            self._person.reset()
            return self._stop(dt, "stopped-stale", stamp)
        if obs.pl != 0 or obs.position is None:
            return self._stop(dt, "stopped-lost", stamp)
        want_linear, want_angular, saturated = self.desired(obs.position)
        self._linear = _ramp(self._linear, want_linear, s.linear_accel_mps2, s.linear_decel_mps2, dt)
        self._angular = _ramp(self._angular, want_angular, s.angular_accel_rps2, s.angular_accel_rps2, dt)
        limited = saturated or abs(self._linear - want_linear) > 1e-9 or abs(self._angular - want_angular) > 1e-9
        return ControlOutput(self._linear, self._angular, "limit" if limited else "following", stamp)

    def _stop(self, dt: float, reason: StopReason, stamp: int) -> ControlOutput:
        s = self.settings
        self._linear = _ramp(self._linear, 0.0, s.brake_decel_mps2, s.brake_decel_mps2, dt)
        self._angular = _ramp(self._angular, 0.0, s.angular_brake_rps2, s.angular_brake_rps2, dt)
        return ControlOutput(self._linear, self._angular, reason, stamp)
