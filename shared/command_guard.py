"""The last check before a velocity reaches the base: one command source, plausible speeds.

Run by whatever talks to the base (the simulator's base today, a ROS 2 bridge): every received
``VelocityCommand`` goes through :meth:`CommandGuard.admit`, and the base is given the speeds of
the returned :class:`GuardVerdict` -- the command's own when it is admitted, zero otherwise.

One source: motion numbers its commands 1, 2, 3, ... (``seq``) and publishes at least 20 per
second. The guard locks onto the first stream it sees and from then on admits a command only if
it continues that stream: ``seq`` larger than the last admitted one, by at most ``max_seq_step``,
and the same ``sender`` when the transport says who sent it (None when it does not: Zenoh 1.10
fills its source information only when the publisher sets it). A command that does not continue
the stream -- a sequence interleaved with motion's, a jump far ahead, another sender -- is a
*second source*: dropped, counted and reported, and for ``conflict_hold_s`` after it the base is
held at zero even on the locked stream's commands, because with two sources the guard cannot know
which is the real one and standing still is the safe answer. A stream that was silent for
``takeover_after_s`` is over (motion restarted and counts from 1 again): the next command starts
a new one.

Plausible speeds: finite and within :class:`shared.plausibility.CommandLimits`; a command outside
them is refused (zero), not clipped -- a controller asking for 1e9 m/s is broken.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from shared.plausibility import CommandLimits, Implausible, Rejections, check_command
from shared.schemas import VelocityCommand


class GuardSettings(BaseModel):
    """Limits and stream rules of :class:`CommandGuard`."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    limits: CommandLimits = Field(default_factory=CommandLimits, description="the base's velocity envelope")
    max_seq_step: int = Field(
        default=200, ge=1, description="a seq further ahead of the last admitted one is another source")
    takeover_after_s: float = Field(
        default=0.5, gt=0.0, description="a stream silent this long is over; a new one may start, s")
    conflict_hold_s: float = Field(
        default=1.0, ge=0.0, description="after a second source, hold the base at zero this long, s")


@dataclass(frozen=True)
class GuardVerdict:
    """What to give the base: ``linear``/``angular`` (zero unless admitted) and why."""

    admitted: bool
    linear: float
    angular: float
    problem: Implausible | None = None
    """Set when the command was refused (counted as a rejection of ``problem.kind``)."""
    held: bool = False
    """Admitted stream, but zeroed because a second source was seen less than ``conflict_hold_s`` ago."""


@dataclass
class _Stream:
    sender: str | None
    last_seq: int
    last_s: float


class CommandGuard:
    """Stateful, pure: feed it every received command with the host monotonic time of arrival."""

    def __init__(self, settings: GuardSettings) -> None:
        self.settings = settings
        self._stream: _Stream | None = None
        self._conflict_until = float("-inf")
        self.second_source = 0
        self.streams_started = 0

    def admit(self, command: VelocityCommand, now_s: float, sender: str | None = None) -> GuardVerdict:
        problem = self._source_problem(command, now_s, sender)
        if problem is not None:
            self.second_source += 1
            self._conflict_until = now_s + self.settings.conflict_hold_s
            return GuardVerdict(False, 0.0, 0.0, problem)
        stream = self._stream
        assert stream is not None
        stream.last_seq, stream.last_s = command.seq, now_s
        problem = check_command(command.linear, command.angular, self.settings.limits)
        if problem is not None:
            return GuardVerdict(False, 0.0, 0.0, problem)
        if now_s < self._conflict_until:
            return GuardVerdict(True, 0.0, 0.0, held=True)
        return GuardVerdict(True, command.linear, command.angular)

    def _source_problem(self, command: VelocityCommand, now_s: float, sender: str | None) -> Implausible | None:
        stream = self._stream
        if stream is None or now_s - stream.last_s >= self.settings.takeover_after_s:
            self._stream = _Stream(sender, command.seq - 1, now_s)
            self.streams_started += 1
            return None
        if sender is not None and stream.sender is not None and sender != stream.sender:
            return Implausible("second-source", f"command {command.seq} from {sender}, "
                                                f"while {stream.sender} is commanding the base")
        step = command.seq - stream.last_seq
        if step <= 0:
            return Implausible("second-source", f"command seq {command.seq} after {stream.last_seq}: "
                                                "another stream is interleaved with the commanding one")
        if step > self.settings.max_seq_step:
            return Implausible("second-source", f"command seq {command.seq} jumps {step} past {stream.last_seq}")
        return None


class GuardedBase:
    """:class:`CommandGuard` with its rejections counted (``shared.plausibility.Rejections``) and
    reported: what a base adapter calls for every received command.

        guarded = GuardedBase(GuardSettings(), Rejections(counters, log))
        linear, angular = guarded.speeds(command)   # give these to the base
    """

    def __init__(self, settings: GuardSettings, rejections: Rejections,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.guard = CommandGuard(settings)
        self.rejections = rejections
        self._clock = clock

    def speeds(self, command: VelocityCommand, sender: str | None = None) -> tuple[float, float]:
        verdict = self.guard.admit(command, self._clock(), sender)
        if verdict.problem is not None:
            self.rejections.reject(verdict.problem, what=f"velocity command {command.seq}")
        return verdict.linear, verdict.angular
