"""How the person moves, seen from the robot: the controller's feed-forward estimates.

Both come from consecutive tracks of one track id, timed by their capture stamps, and restart on
a new track, a gap, or (each on its own) a sample no walking person can produce: a box or depth
jumping to something else.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from shared.geometry import wrap_angle

if TYPE_CHECKING:
    from services.motion.controller import Observation

MAX_PERSON_SPEED_MPS = 3.0
"""Radial speed samples beyond this are depth jumps, not a person walking."""
MAX_BEARING_RATE_RPS = 4.0
"""Bearing rate samples beyond this are a box jumping to something else, not a person walking."""


def _low_pass(value: float, sample: float, dt: float, tau: float) -> float:
    return value + dt / (tau + dt) * (sample - value)


class PersonMotion:
    """Smoothed radial speed and bearing rate of the person.

    * ``radial_speed`` (m/s, positive = walking away): range rate plus the robot's own speed
      along the bearing; quick to fall (``radial_fall_tau_s``), slow to rise (``radial_tau_s``).
    * ``bearing_rate`` (rad/s, counter-clockwise positive): how fast her direction turns in a
      frame that does not turn with the robot (bearing change plus the robot's own turn rate).
    """

    def __init__(self, max_gap_s: float, radial_tau_s: float, radial_fall_tau_s: float,
                 bearing_tau_s: float) -> None:
        self._max_gap_s = max_gap_s
        self._radial_tau_s = radial_tau_s
        self._radial_fall_tau_s = radial_fall_tau_s
        self._bearing_tau_s = bearing_tau_s
        self._last: Observation | None = None
        self.radial_speed = 0.0
        self.bearing_rate = 0.0

    def reset(self) -> None:
        self._last = None
        self.radial_speed = self.bearing_rate = 0.0

    def update(self, obs: Observation, robot_linear: float, robot_angular: float) -> None:
        """Fold in one credible track; the robot's commanded speeds at that moment."""
        last, self._last = self._last, obs
        if obs.position is None or last is None or last.position is None or last.track_id != obs.track_id:
            self.radial_speed = self.bearing_rate = 0.0
            return
        dt = (obs.stamp_ns - last.stamp_ns) * 1e-9
        if dt > self._max_gap_s:
            self.radial_speed = self.bearing_rate = 0.0
            return
        if dt <= 0.0:  # a repeated stamp: no sample, the estimates stand
            return
        before, now = last.position, obs.position
        radial = (now.distance - before.distance) / dt + robot_linear * math.cos(now.bearing)
        if abs(radial) > MAX_PERSON_SPEED_MPS:
            self.radial_speed = 0.0
        else:
            slowing = abs(radial) < abs(self.radial_speed) or radial * self.radial_speed < 0.0
            tau = self._radial_fall_tau_s if slowing else self._radial_tau_s
            self.radial_speed = _low_pass(self.radial_speed, radial, dt, tau)
        turning = wrap_angle(now.bearing - before.bearing) / dt + robot_angular
        if abs(turning) > MAX_BEARING_RATE_RPS:
            self.bearing_rate = 0.0
        else:
            self.bearing_rate = _low_pass(self.bearing_rate, turning, dt, self._bearing_tau_s)
