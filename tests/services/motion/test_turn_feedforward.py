"""The bearing-rate estimate and the turn feed-forward near the image edge."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from services.motion.controller import ControllerSettings, FollowController
from services.motion.estimators import PersonMotion
from shared.geometry import PlanarPoint
from tests.services.motion.scripted import base_response, obs

DT = 1.0 / 30.0
HALF_FOV_RAD = math.atan(320.0 / 575.0)  # the simulated camera's half field of view, 29 degrees
S = ControllerSettings()


def bearing_estimator(tau_s: float) -> PersonMotion:
    return PersonMotion(max_gap_s=0.5, radial_tau_s=S.feedforward_tau_s,
                        radial_fall_tau_s=S.feedforward_fall_tau_s, bearing_tau_s=tau_s)


def test_bearing_rate_of_a_crossing_person_is_her_angular_speed() -> None:
    """Seen from a standing robot, a person crossing at 1 m/s, 1 m ahead, turns at 1 rad/s as
    she passes straight ahead."""
    estimator = bearing_estimator(0.05)
    for k in range(46):  # t from -1 s to +0.5 s
        t = -1.0 + k * DT
        estimator.update(obs(t, 1.0, 1.0 * t), robot_linear=0.0, robot_angular=0.0)
        if abs(t) < 1e-9:
            at_crossing = estimator.bearing_rate
    assert at_crossing == pytest.approx(1.0, abs=0.05)


def test_a_turning_robot_does_not_see_a_standing_person_turn() -> None:
    """The estimate is in a frame that does not turn with the robot."""
    estimator = bearing_estimator(0.15)
    yaw = 0.0
    for k in range(30):
        yaw += 1.2 * DT
        here = PlanarPoint(2.0 * math.cos(-yaw), 2.0 * math.sin(-yaw))  # fixed in the world
        estimator.update(obs(k * DT, here.x, here.y), robot_linear=0.0, robot_angular=1.2)
    assert abs(estimator.bearing_rate) < 1e-6


def test_bearing_rate_restarts_on_a_new_track_and_ignores_jumps() -> None:
    estimator = bearing_estimator(0.05)
    for k in range(10):
        estimator.update(obs(k * DT, 1.0, 0.05 * k), 0.0, 0.0)
    assert estimator.bearing_rate > 1.0
    estimator.update(obs(10 * DT, 1.0, 0.5, track_id=2), 0.0, 0.0)
    assert estimator.bearing_rate == 0.0
    estimator.update(obs(11 * DT, 1.0, -0.5, track_id=2), 0.0, 0.0)  # 0.93 rad in 33 ms
    assert estimator.bearing_rate == 0.0


def with_rate(rate: float) -> FollowController:
    """A controller whose bearing-rate estimate is ``rate`` (the person crossing at constant speed)."""
    ctrl = FollowController(S)
    for k in range(60):
        bearing = -0.5 + rate * k * DT
        ctrl.observe(obs(k * DT, 1.2 * math.cos(bearing), 1.2 * math.sin(bearing)))
    return ctrl


def test_turn_feedforward_only_while_she_heads_for_the_image_edge() -> None:
    ctrl = with_rate(1.0)
    start, full = S.turn_feedforward_edge_rad
    assert ctrl.turn_feedforward(0.0) == 0.0
    assert ctrl.turn_feedforward(start * 0.9) == 0.0  # near the centre: the P law alone
    assert ctrl.turn_feedforward(-full) == 0.0  # heading back towards the centre
    assert ctrl.turn_feedforward(full) == pytest.approx(S.turn_feedforward_gain * 1.0, rel=0.02)
    halfway = ctrl.turn_feedforward((start + full) / 2)
    assert 0.4 < halfway < 0.6


def test_edges_must_be_in_order() -> None:
    with pytest.raises(ValidationError):
        ControllerSettings(turn_feedforward_edge_rad=(0.3, 0.1))


def bearing_after_circling(settings: ControllerSettings, speed: float = 1.7, radius: float = 0.9,
                           seconds: float = 3.0, delay_frames: int = 2) -> float:
    """|bearing| of a person who has walked round the robot for ``seconds`` at ``speed`` on a
    circle of ``radius`` (``turn_and_fast``'s last dash: 1.7 m/s at 0.9 m is 1.9 rad/s), the
    robot turning on the spot at its limits (4 rad/s^2). Each command reaches the base
    ``delay_frames`` frames after the frame it answers."""
    ctrl = FollowController(settings)
    yaw, turn, bearing = 0.0, 0.0, 0.0
    pending = [0.0] * delay_frames
    for k in range(1, int(round(seconds / DT)) + 1):
        t = k * DT
        bearing = speed / radius * t - yaw
        ctrl.observe(obs(t, radius * math.cos(bearing), radius * math.sin(bearing)))
        pending.append(ctrl.step(t).angular)
        want = pending.pop(0)
        turn = base_response(turn, want, settings.angular_accel_rps2, settings.angular_accel_rps2, DT)
        yaw += turn * DT
    return abs(bearing)


def test_a_person_walking_round_the_robot_stays_in_view_only_with_the_feedforward() -> None:
    """The P law alone lags a steady bearing rate by rate / gain (0.95 rad here, outside the
    29-degree half field of view); the feed-forward brings her back inside it. Slowly: from a
    standing start she is out of view for a moment either way (the turn rate needs 0.47 s to
    reach hers), and a 2 rad/s limit leaves 0.1 rad/s to catch up with."""
    with_ff = bearing_after_circling(S)
    without = bearing_after_circling(S.model_copy(update={"turn_feedforward_gain": 0.0}))
    assert without > HALF_FOV_RAD
    assert with_ff < HALF_FOV_RAD
