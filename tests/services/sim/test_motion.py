"""Scripted people: walking time, turning, squatting, waiting."""

from __future__ import annotations

import math

import pytest

from services.sim.walking import Pause, Script, Squat, Timeline, Turn, WaitUntil, Walk


def test_walk_takes_distance_over_speed_after_turning() -> None:
    script = Script(start=(0.0, 0.0), start_yaw_deg=0.0, turn_rate_dps=180.0,
                    actions=(Walk(to=(0.0, 3.0), speed=1.5),))
    timeline = Timeline(script)
    turn = 0.5                                   # 90 deg at 180 deg/s
    assert timeline.duration == pytest.approx(turn + 2.0)
    mid = timeline.at(turn + 1.0)
    assert (mid.x, mid.y) == pytest.approx((0.0, 1.5))
    assert mid.yaw == pytest.approx(math.pi / 2)
    assert mid.swing == 1.0
    end = timeline.at(100.0)
    assert (end.x, end.y) == pytest.approx((0.0, 3.0)) and end.swing == 0.0


def test_turn_pause_squat_wait_until() -> None:
    script = Script(start=(1.0, 1.0), start_yaw_deg=0.0, turn_rate_dps=360.0,
                    actions=(Turn(yaw_deg=180.0), Pause(seconds=1.0), Squat(seconds=2.0), WaitUntil(time_s=10.0),
                             Walk(to=(2.0, 1.0), speed=1.0)))
    timeline = Timeline(script)
    assert abs(timeline.at(0.5).yaw) == pytest.approx(math.pi)
    assert timeline.at(1.2).squat == 0.0
    assert timeline.at(1.5 + 0.7 + 1.0).squat == pytest.approx(1.0)
    assert timeline.at(1.5 + 0.7 + 2.0 + 0.7 + 0.01).squat == pytest.approx(0.0, abs=1e-3)
    assert (timeline.at(9.9).x, timeline.at(9.9).y) == pytest.approx((1.0, 1.0))
    assert timeline.at(10.0 + 0.5 + 0.5).x == pytest.approx(1.5)     # turned back, then walking


def test_time_scale_changes_pace() -> None:
    script = Script(start=(0.0, 0.0), actions=(Walk(to=(2.0, 0.0), speed=1.0),))
    assert Timeline(script, time_scale=1.25).duration == pytest.approx(1.6)
