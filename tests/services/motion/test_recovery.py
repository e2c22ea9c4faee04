"""The drive to where she was last seen (services/motion/recovery.py), on scripted tracks through the
motion core.

A scripted world: a base that does exactly what it is told, a person standing or walking a
scripted path straight ahead, and a stand-in tracker that reports her (PL 0) until she is hidden,
then PL 1 with its box stuck where it lost her, and PL 2 from ``PL2_AFTER_S`` later (as the
tracker's credibility does). Depth frames, when given, are rendered from the base's true pose. No
processes, no Zenoh.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.motion.controller import ControlOutput
from services.motion.core import MotionCore, MotionSettings
from services.motion.obstacles import Pose
from services.motion.recovery import Recovery, RecoverySettings
from services.motion.safety import SafetySettings
from shared.geometry import PlanarPoint, map_to_robot
from shared.schemas import RGBDFrame
from tests.services.motion.test_obstacles import K, column, depth_image, floor
from tests.services.motion.test_search import DT, track_of

PL2_AFTER_S = 1.0
DRIVE = RecoverySettings(enabled=True)
"""The drive is off by default (docs/following.md); these tests turn it on."""
LIMITED = MotionSettings(safety=SafetySettings(enabled=True), recovery=DRIVE)
"""The drive needs the obstacle limiter's view (without it, it does not start)."""


@dataclass
class Run:
    commands: list[ControlOutput] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    poses: list[tuple[float, float, float]] = field(default_factory=list)


def run(person: Callable[[float], tuple[float, float]], seconds: float, hidden_at_s: float,
        settings: MotionSettings | None = None, back_at_s: float | None = None,
        tracks_end_s: float | None = None, pl2: bool = True,
        wall_x: float | None = None, wall_from_s: float = 0.0, frames: bool = True) -> Run:
    """Close the loop: ``person(t)`` her map position; hidden from ``hidden_at_s``, back (PL 0)
    from ``back_at_s``; no tracks after ``tracks_end_s`` (a dead tracker); ``pl2``: the tracker
    reaches PL 2 (else it stays at PL 1); ``wall_x``: a wall 3 m wide across the path at this
    map x from ``wall_from_s``, seen in the depth frames (no detour round it within the limiter's
    0.45 rad); ``frames``:
    depth frames (the floor, and the wall) reach motion."""
    core = MotionCore(settings or LIMITED)
    x = y = yaw = 0.0
    out = Run()
    stuck: tuple[float, float] | None = None
    for seq in range(round(seconds / DT)):
        t = seq * DT
        layers = [floor()]
        if wall_x is not None and t >= wall_from_s:
            # drawn square to the base's heading: near enough while it faces +x within 0.15 rad
            assert abs(yaw) < 0.15 and abs(y) < 0.1
            layers.append(column(wall_x - x, (-1.5, 1.5)))
        if frames:
            core.on_frame(RGBDFrame(stamp_ns=round(t * 1e9), seq=seq, intrinsics=K,
                                    rgb=np.zeros((K.height, K.width, 3), np.uint8), depth=depth_image(*layers)))
        her = map_to_robot(PlanarPoint(*person(t)), x, y, yaw)
        if tracks_end_s is None or t < tracks_end_s:
            seen = t < hidden_at_s or (back_at_s is not None and t >= back_at_s)
            if seen:
                track = track_of(seq, her, 0, None)
                stuck = track.center
            else:
                pl = 2 if pl2 and t - hidden_at_s >= PL2_AFTER_S else 1
                track = track_of(seq, None, pl, stuck, 4.0)
            core.on_track(track, t)
        command = core.command(t)
        out.commands.append(command)
        out.times.append(t)
        out.poses.append((x, y, yaw))
        mid = yaw + 0.5 * command.angular * DT
        x, y = x + command.linear * DT * math.cos(mid), y + command.linear * DT * math.sin(mid)
        yaw += command.angular * DT
    return out


def stands(t: float) -> tuple[float, float]:
    return 2.4, 0.0


def recovering(r: Run) -> list[int]:
    return [i for i, c in enumerate(r.commands) if c.reason == "recovering"]


def test_after_the_stop_at_pl_2_it_drives_slowly_to_the_standoff_from_where_she_was_last_seen() -> None:
    r = run(stands, 12.0, hidden_at_s=2.0)
    drive = recovering(r)
    assert drive, "no recovery drive"
    first = r.times[drive[0]]
    # the stop came first: a zero command within 0.5 s of the loss, and none moving until PL 2
    stop = next(t for t, c in zip(r.times, r.commands) if t >= 2.0 and c.linear == 0.0 and c.angular == 0.0)
    assert stop - 2.0 <= 0.5
    assert first >= 2.0 + PL2_AFTER_S
    assert all(c.linear == 0.0 for t, c in zip(r.times, r.commands) if stop <= t < first)
    # slow, forward, then standing at the standoff from her last credible position
    assert all(0.0 <= r.commands[i].linear <= 0.3 + 1e-9 for i in drive)
    x, y, _ = r.poses[-1]
    gap = math.hypot(2.4 - x, 0.0 - y)
    assert 0.85 <= gap <= 1.0, gap
    last = r.commands[-1]
    assert (last.linear, last.angular, last.reason) == (0.0, 0.0, "stopped-lost")
    moved_at_stop = r.poses[next(i for i, t in enumerate(r.times) if t >= first)][0]
    assert x - moved_at_stop > 0.15   # it did move: from ~1.2-1.3 m of her to 0.9 m


def test_her_last_velocity_carries_the_goal_on_but_only_a_little() -> None:
    def walks_away(t: float) -> tuple[float, float]:
        return 2.2 + 1.0 * t, 0.0   # at 1 m/s: 0.5 s of it would be 0.5 m, the cap is 0.4 m
    r = run(walks_away, 14.0, hidden_at_s=2.0)
    assert recovering(r)
    x, _, _ = r.poses[-1]
    last_seen = walks_away(2.0 - DT)[0]
    assert x <= last_seen + 0.4 - 0.9 + 0.1      # no farther than the capped lead allows
    assert x >= last_seen - 0.9                   # and past the plain last position's standoff


def test_no_drive_at_pl_1_without_an_obstacle_view_towards_something_in_the_way_or_when_turned_off() -> None:
    assert not recovering(run(stands, 8.0, hidden_at_s=2.0, pl2=False))
    assert not recovering(run(stands, 8.0, hidden_at_s=2.0, frames=False))     # blind: it must see its way
    no_limiter = MotionSettings(safety=SafetySettings(enabled=False), recovery=DRIVE)
    assert not recovering(run(stands, 8.0, hidden_at_s=2.0, settings=no_limiter))
    # she went behind a wall: driving there would face the wall, not where she comes back
    assert not recovering(run(lambda t: (4.0, 0.0), 8.0, hidden_at_s=2.0, wall_x=2.6, wall_from_s=1.9))
    off = MotionSettings(safety=SafetySettings(enabled=True), recovery=RecoverySettings(enabled=False))
    r = run(stands, 8.0, hidden_at_s=2.0, settings=off)
    assert not recovering(r) and all(c.linear == 0.0 for t, c in zip(r.times, r.commands) if t >= 2.5)


def test_a_dead_tracker_during_the_drive_stops_the_base_within_half_a_second_for_good() -> None:
    r = run(stands, 10.0, hidden_at_s=2.0, tracks_end_s=3.5)
    drive = recovering(r)
    assert drive and r.times[drive[0]] < 3.5
    zero = next(t for t, c in zip(r.times, r.commands) if t >= 3.5 and c.linear == 0.0 and c.angular == 0.0)
    assert zero - 3.5 <= 0.5
    assert all(c.reason == "stopped-stale" and c.linear == 0.0 for t, c in zip(r.times, r.commands) if t >= zero)


def test_seen_again_during_the_drive_it_follows_her() -> None:
    r = run(stands, 8.0, hidden_at_s=2.0, back_at_s=3.6)
    assert recovering(r)
    after = [c for t, c in zip(r.times, r.commands) if t >= 3.6]
    assert after[0].reason in ("following", "limit") and not any(c.reason == "recovering" for c in after)


def test_the_drive_goes_through_the_obstacle_limiter() -> None:
    """A wall comes between while it drives (a door closing, people): it stops at least the stop
    distance short."""
    r = run(lambda t: (4.2, 0.0), 14.0, hidden_at_s=2.0, wall_x=2.6, wall_from_s=3.3)
    drive = recovering(r)
    assert drive and r.times[drive[0]] < 3.3
    closest = max(x for x, _, _ in r.poses)
    assert closest + 0.25 <= 2.6 - 0.4 + 0.02, closest   # base edge 0.4 m short of the wall


def test_a_blocked_straight_path_with_a_free_heading_beside_it_still_drives_and_the_limiter_steers() -> None:
    """The pure core, with a scripted obstacle view: a man in the straight path to the standoff, the
    way past him 0.3 rad to one side (bystander_at_the_turn); nothing free within 0.45 rad: it stands."""
    def man_ahead(free_beside: float) -> Callable[[float], float]:
        return lambda heading: 0.3 if abs(heading) < 0.2 else (free_beside if heading > 0.25 else 0.0)
    goal_ahead = PlanarPoint(2.5, 0.0)
    past_him = Recovery(DRIVE)
    past_him.seen(goal_ahead, 0.0, 0.0, Pose())
    assert past_him.drive(0.0, Pose(), 0.0, man_ahead(1.2)) is not None and past_him.refused == ""
    walled = Recovery(DRIVE)
    walled.seen(goal_ahead, 0.0, 0.0, Pose())
    assert walled.drive(0.0, Pose(), 0.0, man_ahead(0.5)) is None and walled.refused == "blocked"
    blind = Recovery(DRIVE)
    blind.seen(goal_ahead, 0.0, 0.0, Pose())
    assert blind.drive(0.0, Pose(), 0.0, None) is None and blind.refused == "blind"


def test_the_drive_starts_from_standstill_and_never_exceeds_its_cap_whatever_was_held_before() -> None:
    """A closed-loop run once started the drive at 0.92 m/s: the limiter's hold of the brake ramp
    before the stop had been taken for the drive's own speed."""
    recovery = Recovery(DRIVE)
    recovery.seen(PlanarPoint(2.5, 0.0), 0.0, 0.0, Pose())
    recovery.held(0.92, 0.0)                      # a limited command before the stop
    speeds = [recovery.drive(0.1 * k, Pose(), 0.1 if k else 0.0, lambda heading: 3.0) for k in range(30)]
    linear = [s[0] for s in speeds if s is not None]
    assert linear and linear[0] <= 0.05 and max(linear) <= RecoverySettings().max_linear_mps + 1e-9
