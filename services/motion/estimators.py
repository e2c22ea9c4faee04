"""How the person moves, seen from the robot: the controller's feed-forward estimates.

Both come from consecutive tracks of one track id, timed by their capture stamps, and restart on
a new track, a gap, or a sample no walking person can produce (a box or depth jumping to
something else).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from services.motion.geometry import wrap_angle

if TYPE_CHECKING:
    from services.motion.controller import Observation
    from services.motion.geometry import PlanarPoint

MAX_PERSON_SPEED_MPS = 3.0
"""Radial speed samples beyond this are depth jumps, not a person walking."""
MAX_BEARING_RATE_RPS = 4.0
"""Bearing rate samples beyond this are a box jumping to something else, not a person walking."""


class _Pairs:
    """The previous observation of the same track, and the time since it."""

    def __init__(self, max_gap_s: float) -> None:
        self._max_gap_s = max_gap_s
        self._last: Observation | None = None

    def reset(self) -> None:
        self._last = None

    def step(self, obs: Observation) -> tuple[PlanarPoint, PlanarPoint, float] | None:
        """``(previous position, position, dt)``; None when the estimate must restart (no
        previous position, another track, a gap over ``max_gap_s``). ``dt <= 0`` (a repeated
        stamp) is returned too: no sample, but the estimate stands."""
        last, self._last = self._last, obs
        if obs.position is None or last is None or last.position is None or last.track_id != obs.track_id:
            return None
        dt = (obs.stamp_ns - last.stamp_ns) * 1e-9
        return None if dt > self._max_gap_s else (last.position, obs.position, dt)


class RadialSpeedEstimator:
    """Smoothed radial speed of the person (positive = walking away): range rate plus the robot's
    own speed along the bearing. Quick to fall (``fall_tau_s``), slow to rise (``tau_s``)."""

    def __init__(self, tau_s: float, max_gap_s: float, fall_tau_s: float | None = None) -> None:
        self._tau_s = tau_s
        self._fall_tau_s = tau_s if fall_tau_s is None else fall_tau_s
        self._pairs = _Pairs(max_gap_s)
        self.speed = 0.0

    def reset(self) -> None:
        self._pairs.reset()
        self.speed = 0.0

    def update(self, obs: Observation, robot_linear: float) -> None:
        pair = self._pairs.step(obs)
        if pair is None:
            self.speed = 0.0
            return
        before, now, dt = pair
        if dt <= 0.0:
            return
        sample = (now.distance - before.distance) / dt + robot_linear * math.cos(now.bearing)
        if abs(sample) > MAX_PERSON_SPEED_MPS:
            self.speed = 0.0
            return
        slowing = abs(sample) < abs(self.speed) or sample * self.speed < 0.0
        tau = self._fall_tau_s if slowing else self._tau_s
        self.speed += dt / (tau + dt) * (sample - self.speed)


class BearingRateEstimator:
    """Smoothed rate at which the person's direction turns (rad/s, counter-clockwise positive) in
    a frame that does not turn with the robot: the bearing change plus the robot's own turn rate."""

    def __init__(self, tau_s: float, max_gap_s: float) -> None:
        self._tau_s = tau_s
        self._pairs = _Pairs(max_gap_s)
        self.rate = 0.0

    def reset(self) -> None:
        self._pairs.reset()
        self.rate = 0.0

    def update(self, obs: Observation, robot_angular: float) -> None:
        pair = self._pairs.step(obs)
        if pair is None:
            self.rate = 0.0
            return
        before, now, dt = pair
        if dt <= 0.0:
            return
        sample = wrap_angle(now.bearing - before.bearing) / dt + robot_angular
        if abs(sample) > MAX_BEARING_RATE_RPS:
            self.rate = 0.0
            return
        self.rate += dt / (self._tau_s + dt) * (sample - self.rate)
