"""Unicycle kinematics, acceleration limits, command timeout, odometry drift and SLAM noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim.robot import DiffDriveBase, Pose2D, RobotSettings

DT = 1.0 / 30.0


def _drive(base: DiffDriveBase, seconds: float, linear: float | None, angular: float | None, t0: float = 0.0) -> float:
    t = t0
    for _ in range(int(round(seconds / DT))):
        t += DT
        if linear is not None:
            base.command(linear, angular, t)
        base.step(DT, t)
    return t


def test_straight_line_with_acceleration_limit() -> None:
    settings = RobotSettings(max_linear_accel=0.5)
    base = DiffDriveBase(settings, Pose2D(1.0, 2.0, math.pi / 2))
    _drive(base, 1.0, 1.0, 0.0)
    assert base.linear == pytest.approx(0.5, abs=1e-6)          # 1 s at 0.5 m/s^2
    _drive(base, 2.0, 1.0, 0.0, 1.0)
    assert base.linear == pytest.approx(1.0)
    # Distance: 1 m ramping up over 2 s + 1 s at full speed = 2 m north.
    assert base.pose.x == pytest.approx(1.0, abs=1e-6)
    assert base.pose.y == pytest.approx(2.0 + 2.0, abs=0.05)


def test_turning_in_place_and_arc() -> None:
    base = DiffDriveBase(RobotSettings(max_angular_accel=100.0), Pose2D(0.0, 0.0, 0.0))
    _drive(base, math.pi / 1.0, 0.0, 1.0)         # half a turn at 1 rad/s
    assert abs(base.pose.yaw) == pytest.approx(math.pi, abs=0.05)
    assert math.hypot(base.pose.x, base.pose.y) < 1e-9
    arc = DiffDriveBase(RobotSettings(max_angular_accel=100.0, max_linear_accel=100.0), Pose2D(0.0, 0.0, 0.0))
    _drive(arc, math.pi / 0.5, 0.5, 0.5)         # half a circle of radius 1
    assert arc.pose.x == pytest.approx(0.0, abs=0.03)
    assert arc.pose.y == pytest.approx(2.0, abs=0.03)


def test_speed_limits_clamp_commands() -> None:
    base = DiffDriveBase(RobotSettings(max_linear=0.7, max_angular=1.0), Pose2D(0, 0, 0))
    base.command(5.0, -9.0, 0.0)
    assert base.commanded(0.0) == (0.7, -1.0)


def test_command_timeout_stops_the_robot() -> None:
    settings = RobotSettings(command_timeout_s=0.5, max_linear_accel=1.0)
    base = DiffDriveBase(settings, Pose2D(0, 0, 0))
    t = _drive(base, 1.0, 0.8, 0.0)
    assert base.linear == pytest.approx(0.8)
    t = _drive(base, 0.4, None, None, t)          # silence shorter than the timeout: keeps going
    assert base.linear == pytest.approx(0.8)
    t = _drive(base, 0.2, None, None, t)          # timed out: braking at the acceleration limit
    assert base.linear < 0.8
    _drive(base, 1.0, None, None, t)
    assert base.linear == 0.0 and base.angular == 0.0
    x = base.pose.x
    _drive(base, 1.0, None, None, t + 1.0)
    assert base.pose.x == x                        # stays stopped


def test_non_finite_command_refused() -> None:
    base = DiffDriveBase(RobotSettings(), Pose2D(0, 0, 0))
    with pytest.raises(ValueError):
        base.command(float("nan"), 0.0, 0.0)
    assert base.commanded(0.0) == (0.0, 0.0)


def test_odometry_drifts_slam_is_close() -> None:
    base = DiffDriveBase(RobotSettings(), Pose2D(2.0, 1.0, 0.0))
    _drive(base, 10.0, 0.8, 0.2)
    truth = base.pose
    # Odometry lives in its own frame (starts at zero) and drifts from the truth.
    start = Pose2D(2.0, 1.0, 0.0)
    odo_in_map = (start.x + base.odom.x, start.y + base.odom.y)
    error = math.dist(odo_in_map, (truth.x, truth.y))
    assert 0.01 < error < 0.5
    assert base.odom.yaw != pytest.approx(truth.yaw, abs=1e-3)
    rng = np.random.default_rng(0)
    errors = [math.dist((p.x, p.y), (truth.x, truth.y)) for p in (base.slam(rng) for _ in range(200))]
    assert 0.005 < float(np.mean(errors)) < 0.06


def test_bumper_stops_robot_at_walls_and_people() -> None:
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import Simulation
    from tests.services.sim.sim_studio import LOW_RES

    sim = Simulation(get_scenario("short_disappearance"), 1, LOW_RES, closed_loop=True)
    sim.step()
    sim.base.pose = Pose2D(0.0, 3.0, math.pi / 2)        # facing the north wall (y = 4), 1 m away
    for _ in range(90):
        sim.command(1.0, 0.0)
        sim.step()
    assert sim.bumps >= 1
    assert 3.5 < sim.base.pose.y < 4.0 - 0.25 + 1e-9      # stopped at the wall, not through it
    assert sim.base.linear < 1.0


def test_bumper_stops_robot_before_a_person() -> None:
    from services.sim.collision import PERSON_RADIUS_M, ROBOT_RADIUS_M
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import Simulation
    from tests.services.sim.sim_studio import LOW_RES

    sim = Simulation(get_scenario("turn_and_fast"), 1, LOW_RES, closed_loop=True)   # target stands at (2, -1)
    sim.step()
    for _ in range(70):                                   # 2.3 s at up to 1 m/s straight at her
        sim.command(1.0, 0.0)
        sim.step()
    gap = math.dist((sim.base.pose.x, sim.base.pose.y), (2.0, -1.0))
    assert sim.bumps >= 1
    assert ROBOT_RADIUS_M + PERSON_RADIUS_M - 0.05 < gap < ROBOT_RADIUS_M + PERSON_RADIUS_M + 0.1


def test_the_bumper_publishes_bumps_contact_time_and_what_it_touched() -> None:
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import Simulation
    from tests.services.sim.sim_studio import LOW_RES

    sim = Simulation(get_scenario("short_disappearance"), 1, LOW_RES, closed_loop=True)
    step = sim.step()
    first = step.contact
    assert first.bumps == 0 and first.contact_s == 0.0 and first.touching == ()
    ids, box = step.truth.visible_ids, step.truth.target_box
    assert ids is not None and box is not None
    assert (ids.columns * ids.step_px, ids.rows * ids.step_px) == (LOW_RES.camera.width, LOW_RES.camera.height)
    assert ids.person_at(*box.center) == sim.target_index         # her visible pixels under her box centre
    assert ids.person_at(1.0, 1.0) is None
    assert first.clearance_m is not None and first.target_clearance_m is not None
    sim.base.pose = Pose2D(0.0, 3.0, math.pi / 2)        # facing the north wall (y = 4), 1 m away
    contacts = []
    for _ in range(90):
        sim.command(1.0, 0.0)
        contacts.append(sim.step().contact)
    last = contacts[-1]
    assert last.bumps == sim.bumps >= 1 and "wall" in last.touching
    touching_frames = sum(1 for c in contacts if c.touching)
    assert last.contact_s >= touching_frames / LOW_RES.fps - 1e-9 > 0.0
    assert min(c.clearance_m for c in contacts if c.clearance_m is not None) <= 0.02
    assert [c.bumps for c in contacts] == sorted(c.bumps for c in contacts)   # cumulative
