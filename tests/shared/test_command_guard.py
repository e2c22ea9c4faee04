"""The command guard (shared.command_guard): one command source, plausible speeds, counted refusals."""

from __future__ import annotations

import logging

from shared.command_guard import CommandGuard, GuardedBase, GuardSettings
from shared.plausibility import Rejections
from shared.runtime import Counters
from shared.schemas import VelocityCommand

SETTINGS = GuardSettings()


def cmd(seq: int, linear: float = 0.5, angular: float = 0.1) -> VelocityCommand:
    return VelocityCommand(stamp_ns=seq, seq=seq, linear=linear, angular=angular, reason="following")


def test_one_stream_is_admitted_as_it_is() -> None:
    guard = CommandGuard(SETTINGS)
    verdicts = [guard.admit(cmd(seq), seq * 0.05) for seq in range(1, 50)]
    assert all(v.admitted and (v.linear, v.angular) == (0.5, 0.1) for v in verdicts)
    assert guard.second_source == 0 and guard.streams_started == 1


def test_an_interleaved_second_stream_is_dropped_and_the_base_held_at_zero() -> None:
    guard = CommandGuard(SETTINGS)
    t = 0.0
    for seq in range(1, 21):
        guard.admit(cmd(seq), t)
        t += 0.05
    verdicts = []
    for i in range(20):   # the intruder counts from 1 with 1e9 m/s ... then 1 m/s, interleaved with motion
        verdicts.append(("intruder", guard.admit(cmd(1 + i, linear=1.0), t)))
        verdicts.append(("motion", guard.admit(cmd(21 + i), t + 0.01)))
        t += 0.05
    intruder = [v for who, v in verdicts if who == "intruder"]
    motion = [v for who, v in verdicts if who == "motion"]
    assert all(not v.admitted and v.problem is not None and v.problem.kind == "second-source" for v in intruder)
    assert all(v.admitted and v.held for v in motion)          # motion's stream, zeroed while in conflict
    assert all((v.linear, v.angular) == (0.0, 0.0) for _, v in verdicts)
    assert guard.second_source == 20
    later = guard.admit(cmd(41), t + SETTINGS.conflict_hold_s)
    assert later.admitted and not later.held and later.linear == 0.5


def test_a_sequence_far_ahead_or_another_sender_is_a_second_source() -> None:
    guard = CommandGuard(SETTINGS)
    guard.admit(cmd(1), 0.0, sender="motion-zid")
    assert guard.admit(cmd(10**9), 0.05, sender="motion-zid").problem.kind == "second-source"
    assert guard.admit(cmd(2), 0.06, sender="somebody-else").problem.kind == "second-source"
    assert guard.admit(cmd(2), 0.07, sender="motion-zid").admitted


def test_a_restarted_motion_takes_over_after_the_old_stream_went_silent() -> None:
    guard = CommandGuard(SETTINGS)
    for seq in range(100, 110):
        guard.admit(cmd(seq), seq * 0.05)
    restart_at = 109 * 0.05 + SETTINGS.takeover_after_s
    verdict = guard.admit(cmd(1), restart_at)
    assert verdict.admitted and not verdict.held and verdict.linear == 0.5
    assert guard.streams_started == 2 and guard.second_source == 0


def test_out_of_limit_commands_give_zero_and_are_counted_in_health_counters(caplog) -> None:
    counters = Counters()
    now = [0.0]
    base = GuardedBase(SETTINGS, Rejections(counters, logging.getLogger("test.guard")), clock=lambda: now[0])
    speeds = []
    for seq, (linear, angular) in enumerate([(0.5, 0.0), (1e9, 0.0), (1e308, 0.0), (0.3, 7.0), (-5.0, 0.0),
                                             (1.2, -2.0)], start=1):
        speeds.append(base.speeds(cmd(seq, linear, angular)))
        now[0] += 0.05
    assert speeds == [(0.5, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (1.2, -2.0)]
    assert counters.rejected == 4 and counters.rejected_kinds == {"command-over-limit": 4}
