"""Scripted motion of a person: walk to waypoints, turn, pause, squat, wait for a time, repeat.

A script compiles once into time segments; :meth:`Timeline.at` interpolates the body state at any
sim time. Walking to a waypoint first turns on the spot (people turn fast, ``turn_rate_dps``) and
then walks straight at the given speed; the gait phase follows the distance walked.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

from shared.geometry import wrap_angle

STRIDE_M = 1.3
"""Distance of one full gait cycle (two steps)."""
SQUAT_TRANSITION_S = 0.7


class _Action(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Walk(_Action):
    kind: Literal["walk"] = "walk"
    to: tuple[float, float] = Field(description="waypoint on the floor, metres")
    speed: float = Field(default=1.2, gt=0, description="walking speed, m/s")


class Turn(_Action):
    kind: Literal["turn"] = "turn"
    yaw_deg: float = Field(description="heading to turn to, degrees CCW from map x")


class Pause(_Action):
    kind: Literal["pause"] = "pause"
    seconds: float = Field(gt=0, description="stand still this long")


class Squat(_Action):
    kind: Literal["squat"] = "squat"
    seconds: float = Field(gt=0, description="time spent down (plus a transition each way)")


class WaitUntil(_Action):
    kind: Literal["wait_until"] = "wait_until"
    time_s: float = Field(ge=0, description="stand still until this sim time")


class Repeat(_Action):
    """The same actions again and again (a scenario file spells a sway or a patrol once)."""

    kind: Literal["repeat"] = "repeat"
    times: int = Field(ge=1, le=10_000, description="how many times to play ``actions``")
    actions: tuple[Action, ...] = Field(description="the actions to repeat, in order")


Action = Annotated[Walk | Turn | Pause | Squat | WaitUntil | Repeat, Field(discriminator="kind")]
Repeat.model_rebuild()


def flatten(actions: Iterable[Action]) -> Iterator[Action]:
    """The actions in play order, every ``Repeat`` unrolled."""
    for action in actions:
        if isinstance(action, Repeat):
            for _ in range(action.times):
                yield from flatten(action.actions)
        else:
            yield action


class Script(_Action):
    """Where a person starts and what they do."""

    start: tuple[float, float] = Field(description="initial position, metres")
    start_yaw_deg: float = Field(default=0.0, description="initial heading, degrees")
    actions: tuple[Action, ...] = ()
    turn_rate_dps: float = Field(default=300.0, gt=0, description="turning speed on the spot")


@dataclass(frozen=True)
class BodyState:
    """A person at one instant."""

    x: float
    y: float
    yaw: float
    gait_phase: float   # radians
    swing: float        # 0 standing .. 1 walking at full stride
    squat: float        # 0 standing .. 1 fully down


@dataclass(frozen=True)
class _Segment:
    t0: float
    t1: float
    x0: float
    y0: float
    x1: float
    y1: float
    yaw0: float
    yaw1: float
    squat0: float
    squat1: float
    dist0: float
    walking: bool



class Timeline:
    """The compiled script."""

    def __init__(self, script: Script, time_scale: float = 1.0) -> None:
        self.segments: list[_Segment] = []
        x, y, yaw = script.start[0], script.start[1], math.radians(script.start_yaw_deg)
        t, dist = 0.0, 0.0
        rate = math.radians(script.turn_rate_dps)

        def add(dt: float, x1: float, y1: float, yaw1: float, s0: float, s1: float, walking: bool) -> None:
            nonlocal t, x, y, yaw, dist
            if dt <= 0:
                return
            self.segments.append(_Segment(t, t + dt, x, y, x1, y1, yaw, yaw1, s0, s1, dist, walking))
            dist += math.hypot(x1 - x, y1 - y)
            t, x, y, yaw = t + dt, x1, y1, yaw1

        for action in flatten(script.actions):
            if isinstance(action, Walk):
                dx, dy = action.to[0] - x, action.to[1] - y
                length = math.hypot(dx, dy)
                if length < 1e-6:
                    continue
                heading = yaw + wrap_angle(math.atan2(dy, dx) - yaw)
                add(abs(heading - yaw) / rate, x, y, heading, 0, 0, False)
                add(length / (action.speed * time_scale), action.to[0], action.to[1], heading, 0, 0, True)
            elif isinstance(action, Turn):
                target = yaw + wrap_angle(math.radians(action.yaw_deg) - yaw)
                add(abs(target - yaw) / rate, x, y, target, 0, 0, False)
            elif isinstance(action, Pause):
                add(action.seconds, x, y, yaw, 0, 0, False)
            elif isinstance(action, Squat):
                add(SQUAT_TRANSITION_S, x, y, yaw, 0, 1, False)
                add(action.seconds, x, y, yaw, 1, 1, False)
                add(SQUAT_TRANSITION_S, x, y, yaw, 1, 0, False)
            elif isinstance(action, WaitUntil):
                add(action.time_s - t, x, y, yaw, 0, 0, False)
        self.end = _Segment(t, math.inf, x, y, x, y, yaw, yaw, 0, 0, dist, False)
        self.starts = [s.t0 for s in self.segments]

    @property
    def duration(self) -> float:
        return self.end.t0

    def at(self, time_s: float) -> BodyState:
        index = bisect.bisect_right(self.starts, time_s) - 1
        if index < 0:   # before the script starts: the initial pose
            first = self.segments[0] if self.segments else self.end
            return BodyState(first.x0, first.y0, wrap_angle(first.yaw0), 0.0, 0.0, 0.0)
        seg = self.segments[index]
        if time_s >= seg.t1:   # past the last segment: the final pose
            return BodyState(self.end.x0, self.end.y0, wrap_angle(self.end.yaw0), 0.0, 0.0, 0.0)
        k = (time_s - seg.t0) / (seg.t1 - seg.t0)
        x = seg.x0 + (seg.x1 - seg.x0) * k
        y = seg.y0 + (seg.y1 - seg.y0) * k
        dist = seg.dist0 + math.hypot(x - seg.x0, y - seg.y0)
        squat = seg.squat0 + (seg.squat1 - seg.squat0) * (0.5 - 0.5 * math.cos(math.pi * k))
        # Ease the stride in and out over the first/last 0.3 s of a walk.
        ramp = min(1.0, (time_s - seg.t0) / 0.3, (seg.t1 - time_s) / 0.3) if seg.walking else 0.0
        return BodyState(x, y, wrap_angle(seg.yaw0 + (seg.yaw1 - seg.yaw0) * k),
                         2 * math.pi * dist / STRIDE_M, ramp, squat)
