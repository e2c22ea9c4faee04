"""The search after a loss (services/motion/search.py), on scripted tracks through the motion core.

A scripted world: a base that does exactly what it is told, a person who walks a scripted path,
and a stand-in tracker that reports her (PL 0) while her bearing is within ``LOST_BEYOND_RAD`` and
she is not hidden, then PL 1 with its box stuck where it lost her and the background's depth, and
PL 2 from ``PL2_AFTER_S`` later (as the tracker's credibility does). No processes, no Zenoh.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from services.motion.controller import ControlOutput
from services.motion.core import MotionCore, MotionSettings
from services.motion.recovery import RecoverySettings
from services.motion.search import SearchSettings
from shared.geometry import CameraMount, PlanarPoint, base_to_camera, kinect_intrinsics, map_to_robot, wrap_angle
from shared.schemas import Box, TargetTrack

DT = 1.0 / 30.0
LOST_BEYOND_RAD = 0.42
PL2_AFTER_S = 1.0
K = kinect_intrinsics()
MOUNT = CameraMount()


def track_of(seq: int, at: PlanarPoint | None, pl: int, stuck: tuple[float, float] | None,
             lost_depth: float = 3.0) -> TargetTrack:
    """A track of her body axis at ``at`` (base_link), or, lost, of the stuck box at ``lost_depth``
    (the background behind where she was, or something that came in front of her)."""
    if at is None:
        assert stuck is not None
        u, v, depth = stuck[0], stuck[1], lost_depth
    else:
        sight = math.hypot(at.x - MOUNT.forward_m, at.y - MOUNT.left_m)
        surface = np.array([[at.x - 0.1 * (at.x - MOUNT.forward_m) / sight,
                             at.y - 0.1 * (at.y - MOUNT.left_m) / sight, MOUNT.height_m]])
        x, y, depth = base_to_camera(surface, MOUNT)[0]
        u, v = K.fx * x / depth + K.cx, K.fy * y / depth + K.cy
    return TargetTrack(stamp_ns=round(seq * DT * 1e9), seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=u - 40, y=v - 100, w=80, h=200), center=(u, v), depth_m=float(depth),
                       psr=12.0, psr_aver=11.0, pl=pl, learned=pl == 0, latency_ms=10.0)  # type: ignore[arg-type]


@dataclass
class Run:
    commands: list[ControlOutput] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    lost_at_s: float | None = None


DEFAULT = SearchSettings(enabled=True)   # off by default; these tests are of the search itself


def run(person: Callable[[float], tuple[float, float]], seconds: float, search: SearchSettings = DEFAULT,
        hidden: Callable[[float], bool] = lambda t: False, back_at_s: float | None = None,
        tracks_end_s: float | None = None, lost_depth: float = 3.0) -> Run:
    """Close the loop for ``seconds``: ``person(t)`` her map position; ``hidden(t)``: out of sight
    inside the view; from ``back_at_s`` the tracker has her again (PL 0, a new credible track);
    after ``tracks_end_s`` no track comes any more (a dead tracker)."""
    # the search alone: the drive to where she was last seen (on by default) is tested in test_recovery
    core = MotionCore(MotionSettings(search=search, recovery=RecoverySettings(enabled=False)))
    x = y = yaw = 0.0
    out = Run()
    stuck: tuple[float, float] | None = None
    for seq in range(round(seconds / DT)):
        t = seq * DT
        bearing_of = map_to_robot(PlanarPoint(*person(t)), x, y, yaw)
        if tracks_end_s is None or t < tracks_end_s:
            seen = abs(bearing_of.bearing) < LOST_BEYOND_RAD and not hidden(t)
            if back_at_s is not None and t >= back_at_s:
                seen = True
            if out.lost_at_s is None and not seen:
                out.lost_at_s = t
            if seen and (out.lost_at_s is None or (back_at_s is not None and t >= back_at_s)):
                track = track_of(seq, bearing_of, 0, None)
                stuck = track.center
            else:
                lost_for = t - (out.lost_at_s or t)
                track = track_of(seq, None, 2 if lost_for >= PL2_AFTER_S else 1, stuck, lost_depth)
            core.on_track(track, t)
        command = core.command(t)
        out.commands.append(command)
        out.times.append(t)
        out.yaw.append(yaw)
        mid = yaw + 0.5 * command.angular * DT
        x, y = x + command.linear * DT * math.cos(mid), y + command.linear * DT * math.sin(mid)
        yaw += command.angular * DT
    return out


def walks_out_left(t: float) -> tuple[float, float]:
    """Standing 1.2 m ahead for 1 s, then running 1.6 m to the robot's left at 2.5 m/s, then standing.

    Faster than the base turns after her: walking (up to 2 m/s at 0.8-1.2 m) the following law's
    turn keeps her in the image here, and nothing is lost."""
    return 1.2, min(max(t - 1.0, 0.0), 0.64) * 2.5


def searching(r: Run) -> list[int]:
    return [i for i, c in enumerate(r.commands) if c.reason == "searching"]


def test_lost_at_the_side_of_the_image_it_stops_looks_towards_her_then_back_where_it_lost_her() -> None:
    r = run(walks_out_left, 10.0)
    assert r.lost_at_s is not None
    turns = searching(r)
    assert turns, "no search"
    first = turns[0]
    # only at PL 2, and the stop came first: a zero stopped-lost command before the first turn
    assert r.times[first] >= r.lost_at_s + PL2_AFTER_S
    between = r.commands[next(i for i, t in enumerate(r.times) if t >= r.lost_at_s):first]
    assert all(c.reason == "stopped-lost" for c in between)
    assert between[-1].linear == 0.0 and between[-1].angular == 0.0
    # in place, at most the capped rate, one spell
    assert all(r.commands[i].linear == 0.0 for i in turns)
    assert all(abs(r.commands[i].angular) <= SearchSettings().max_angular_rps for i in turns)
    assert turns == list(range(first, turns[-1] + 1))
    # it looks towards her (left) until her whole body is back in the image (she stands 2 m away
    # at (1.2, 1.6), 0.25 m wide: +-0.125 rad; the prediction carried her on at 2.5 m/s, so it
    # turns a little past her), stands looking, then turns back to where it lost her
    home, peak = r.yaw[first], max(r.yaw[i] for i in turns)
    assert abs(wrap_angle(math.atan2(1.6, 1.2) - peak)) < math.atan2(K.width / 2, K.fx) - 0.125
    dwell = [i for i in turns if r.yaw[i] == peak or abs(r.commands[i].angular) < 1e-9]
    assert len(dwell) * DT >= SearchSettings().dwell_s - 0.1
    assert abs(wrap_angle(r.yaw[turns[-1] + 1] - home)) <= SearchSettings().facing_rad + 0.05
    after = r.commands[turns[-1] + 1:]
    assert after[-1].linear == 0.0 and after[-1].angular == 0.0 and after[-1].reason == "stopped-lost"
    assert not any(c.reason == "searching" for c in after)


def peak_yaw(r: Run) -> float:
    return max(r.yaw[i] for i in searching(r))


def test_her_predicted_bearing_is_where_she_walked_on_not_only_where_she_was_last_seen() -> None:
    no_horizon = DEFAULT.model_copy(update={"horizon_s": 0.0})
    assert peak_yaw(run(walks_out_left, 8.0)) > peak_yaw(run(walks_out_left, 8.0, no_horizon)) + 0.05


def test_lost_in_the_middle_of_the_image_it_stands_where_she_vanished() -> None:
    """Hidden inside the view (a door frame, a pillar): turning in place cannot look past it."""
    r = run(lambda t: (1.2 + 0.6 * min(max(t - 1.0, 0.0), 1.0), 0.1), 6.0, hidden=lambda t: t > 1.5)
    assert r.lost_at_s is not None and not searching(r)
    assert r.commands[-1].linear == 0.0 and r.commands[-1].angular == 0.0


def test_lost_at_the_side_behind_something_nearer_it_stands() -> None:
    """A door frame swept into her box as she went round it (distractor): the lost box measures a
    surface nearer than she was, so she is hidden, not out of the image, and a turn shows a wall."""
    assert searching(run(walks_out_left, 8.0, lost_depth=2.0))   # farther than she was: out of the image
    hidden = run(walks_out_left, 8.0, lost_depth=0.6)
    assert hidden.lost_at_s is not None and not searching(hidden)
    assert hidden.commands[-1].linear == 0.0 and hidden.commands[-1].angular == 0.0


def test_no_search_when_it_is_turned_off() -> None:
    r = run(walks_out_left, 8.0, SearchSettings(enabled=False))
    assert not searching(r)
    assert r.commands[-1].angular == 0.0


def test_she_is_back_and_credible_normal_following_takes_over_at_once() -> None:
    base = run(walks_out_left, 8.0)
    back = run(walks_out_left, 8.0, back_at_s=base.times[searching(base)[0]] + 0.2)
    i = next(i for i, t in enumerate(back.times) if t >= base.times[searching(base)[0]] + 0.2)
    assert back.commands[i - 1].reason == "searching"
    assert back.commands[i].reason in ("following", "limit")
    assert not any(c.reason == "searching" for c in back.commands[i:])


def test_a_dead_tracker_during_the_search_stops_the_turn_within_the_staleness_limit() -> None:
    base = run(walks_out_left, 8.0)
    dies_s = base.times[searching(base)[0]] + 0.3
    r = run(walks_out_left, 8.0, tracks_end_s=dies_s)
    stale = MotionSettings().controller.stale_after_s
    late = [c for c, t in zip(r.commands, r.times) if t > dies_s + stale + 0.1]
    assert late and all(c.reason == "stopped-stale" and c.linear == 0.0 and c.angular == 0.0 for c in late)


def test_the_turn_towards_her_ends_at_its_time_limit() -> None:
    r = run(walks_out_left, 8.0, DEFAULT.model_copy(update={"time_limit_s": 0.3}))
    turns = searching(r)
    left = [i for i in turns if r.commands[i].angular > 0.0]
    ramp_down = SearchSettings().max_angular_rps / SearchSettings().angular_accel_rps2
    assert left and r.times[left[-1]] - r.times[turns[0]] <= 0.3 + ramp_down + 1e-9
    assert peak_yaw(r) < math.atan2(1.6, 1.2) - 0.3


def test_settings_refuse_a_turn_rate_beyond_the_base() -> None:
    with pytest.raises(ValueError):
        SearchSettings(max_angular_rps=3.0)
