"""The figures ``./run docker-test`` checks: the closed-loop goals and the crash-recovery times.

The goals are those of ``./run demo``'s table (README, docs/closed_loop.md) and of the closed-loop
tests (tests/closed_loop): the distance error median, no time following a non-target, the
frame-to-command latency median, the stop after each disappearance and following again after
each return.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from shared.codec import decode
from shared.keys import Keys
from shared.recording.mcapfile import RecordingReader
from shared.schemas import VelocityCommand


@dataclass(frozen=True)
class Goal:
    label: str
    holds: Callable[[dict], bool]
    shown: Callable[[dict], str]


def _seconds(values: Sequence[float | None]) -> str:
    return ", ".join("never" if v is None else f"{v:.2f} s" for v in values) or "none"


STOP_WITHIN_S = 0.5
FOLLOW_AGAIN_WITHIN_S = 3.0
GOALS = (
    Goal("distance error median <= 0.2 m",
         lambda m: m["distance_error_median_m"] is not None and m["distance_error_median_m"] <= 0.2,
         lambda m: f"{m['distance_error_median_m']:.2f} m" if m["distance_error_median_m"] is not None else "n/a"),
    Goal("following a non-target person = 0 s",
         lambda m: m["time_following_non_target_s"] == 0.0, lambda m: f"{m['time_following_non_target_s']:.2f} s"),
    Goal("frame-to-command latency median <= 40 ms",
         lambda m: m["latency_median_ms"] is not None and m["latency_median_ms"] <= 40.0,
         lambda m: f"{m['latency_median_ms']:.1f} ms" if m["latency_median_ms"] is not None else "n/a"),
    Goal(f"stopped within {STOP_WITHIN_S} s of each disappearance (at least one)",
         lambda m: bool(m["stop_after_vanish_s"]) and all(v is not None and v <= STOP_WITHIN_S
                                                          for v in m["stop_after_vanish_s"]),
         lambda m: _seconds(m["stop_after_vanish_s"])),
    Goal(f"following again within {FOLLOW_AGAIN_WITHIN_S} s of each return (at least one)",
         lambda m: bool(m["follow_after_return_s"]) and all(v is not None and v <= FOLLOW_AGAIN_WITHIN_S
                                                            for v in m["follow_after_return_s"]),
         lambda m: _seconds(m["follow_after_return_s"])),
)


def check_goals(metrics: dict) -> list[str]:
    """What misses its goal, in words (empty: every goal holds)."""
    return [f"{goal.label}: {goal.shown(metrics)}" for goal in GOALS if not goal.holds(metrics)]


def goals_table(metrics: dict) -> str:
    rows = [f"| {goal.label} | {goal.shown(metrics)} | {'holds' if goal.holds(metrics) else 'MISSED'} |"
            for goal in GOALS]
    return "\n".join(["| goal | measured | |", "|---|---|---|", *rows]) + "\n"


@dataclass(frozen=True)
class Crash:
    """One service SIGKILLed during the crash run (wall-clock seconds since the epoch)."""

    service: str
    killed_at: float
    restarted_at: float


MOVING_EPS = 1e-3
FOLLOW_REASONS = ("following", "limit")


def follows(command: VelocityCommand) -> bool:
    return command.reason in FOLLOW_REASONS and (abs(command.linear) > MOVING_EPS or abs(command.angular) > MOVING_EPS)


def commands(recording: Path, robot_id: str = "robot1") -> list[tuple[float, VelocityCommand]]:
    """Every recorded ``motion/cmd_vel`` with the recorder's receive time (s since the epoch)."""
    key = Keys(robot_id).cmd_vel.key
    return [(message.log_time_ns / 1e9, decode(message.payload, VelocityCommand))
            for message in RecordingReader(recording) if message.key == key]


def crash_figures(recording: Path, crashes: Sequence[Crash]) -> list[dict]:
    """Per crash: first zero command, restart and following again, in s after the SIGKILL."""
    received = commands(recording)
    rows = []
    for crash in crashes:
        after = [(t, c) for t, c in received if t >= crash.killed_at]
        stop = next((t for t, c in after if not follows(c)), None)
        follow = next((t for t, c in after if t >= crash.restarted_at and follows(c)), None)
        rows.append({"service": crash.service,
                     "stop_s": None if stop is None else round(stop - crash.killed_at, 2),
                     "restart_s": round(crash.restarted_at - crash.killed_at, 2),
                     "follow_s": None if follow is None else round(follow - crash.killed_at, 2)})
    return rows
