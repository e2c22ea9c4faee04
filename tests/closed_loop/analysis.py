"""Judging a closed-loop run from what the watch received (pure: no processes, no bus).

Times: every message carries its capture stamp (sim time; a command carries the stamp of the
track it is based on) and the watch's receive time (host monotonic). In lockstep the world only
advances when the loop answers, so delays are measured in *sim* time: the sim time at which a
command reaches the base is the stamp of the newest frame the simulator had published when the
command arrived (:class:`SimClock`). Wall-clock delays are reported beside them.

Definitions (docs/closed_loop.md):

* the target is *gone* when the simulator finds no box for it or less than ``GONE_FRACTION`` of
  it is unoccluded, and *back* when it has a box and at least ``BACK_FRACTION`` is visible; an
  absence is a gone spell of at least ``MIN_ABSENCE_S``;
* its *face is visible* when it is back and faces the camera (its heading within
  ``FACE_MAX_ANGLE_DEG`` of the direction to the robot) no farther than ``FACE_MAX_RANGE_M``, with
  the head wholly inside the image (``image_boxes.face_in_image``);
* the robot *stops* at the first zero command with a ``stopped-*`` reason; it *follows* when a
  command moves it with the reason ``following``/``limit`` and the track it is based on lies on
  the target (:func:`track_on_target`); it *drives on* while she is gone with a moving
  ``following``/``limit`` command or any linear speed: a ``searching`` turn in place (linear 0,
  after the stop) does not count, nor a ``recovering`` drive after the stop (slow, to a fixed
  point where she was last seen, following no box; reported apart) (:func:`drives_on`);
* a track lies *on another person* when its centre lies on that person's visible pixels at a
  matching depth (``lab.report.judge.box_subject``, from the simulator's ``visible_ids``); for
  ground truth without them, as ``tests.closed_loop.image_boxes.track_on_other_person`` decides;
* durations are sim time: each frame lasts until the next, under the newest command received
  before the next (``lab.report.judge.commands_in_effect``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

from lab.report.judge import Judgement, braking, judge
from lab.report.metrics import moving, stopped_following
from shared.schemas import GroundTruth, PersonState, VelocityCommand
from tests.closed_loop.graph import Streams
from tests.closed_loop.image_boxes import (
    face_in_image,
    on_target,
    person_box,
    track_on_other_person,
    track_on_target,
)

GONE_FRACTION = 0.1
BACK_FRACTION = 0.5
MIN_ABSENCE_S = 0.3
FACE_MAX_ANGLE_DEG = 45.0
FACE_MAX_RANGE_M = 3.5
MOVING_EPS = 1e-3
FOLLOW_REASONS = ("following", "limit")
STOP_REASONS = ("stopped-lost", "stopped-stale")
RECOVERY_MAX_LINEAR_MPS = 0.3
"""A ``recovering`` command faster than this is driving on (services/motion/recovery.py's cap)."""


class SimClock:
    """Host receive time -> sim time of the newest frame published by then (and back)."""

    def __init__(self, truth: list[tuple[float, GroundTruth]]) -> None:
        self._wall = [w for w, _ in truth]
        self._sim = [g.stamp_ns / 1e9 for _, g in truth]

    def sim_at(self, wall: float) -> float:
        i = bisect.bisect_right(self._wall, wall) - 1
        return self._sim[max(i, 0)]

    def wall_at(self, sim: float) -> float:
        i = bisect.bisect_left(self._sim, sim - 1e-9)
        return self._wall[min(i, len(self._wall) - 1)]


def gone(truth: GroundTruth) -> bool:
    return truth.target_box is None or truth.visible_fraction < GONE_FRACTION


def back(truth: GroundTruth) -> bool:
    return truth.target_box is not None and truth.visible_fraction >= BACK_FRACTION


def target_of(truth: GroundTruth) -> PersonState | None:
    return next((p for p in truth.people if p.is_target), None)


def face_visible(truth: GroundTruth) -> bool:
    target = target_of(truth)
    if not back(truth) or target is None or truth.robot is None:
        return False
    to_robot = math.atan2(truth.robot.y - target.y, truth.robot.x - target.x)
    off = abs((to_robot - target.yaw + math.pi) % (2 * math.pi) - math.pi)
    distance = math.hypot(truth.robot.x - target.x, truth.robot.y - target.y)
    return (math.degrees(off) <= FACE_MAX_ANGLE_DEG and distance <= FACE_MAX_RANGE_M
            and face_in_image(target, truth.robot.x, truth.robot.y, truth.robot.yaw))


@dataclass(frozen=True)
class Absence:
    """One disappearance of the target (sim seconds)."""

    vanished_s: float
    returned_s: float | None
    face_back_s: float | None


def absences(truth: list[tuple[float, GroundTruth]]) -> list[Absence]:
    """The target's disappearances after it was first seen back, in order (hysteresis between
    ``gone`` and ``back``); the face is looked for from the return until the next disappearance."""
    spells: list[tuple[float, float | None]] = []
    seen = False
    gone_since: float | None = None
    for _, g in truth:
        t = g.stamp_ns / 1e9
        if gone_since is None:
            if seen and gone(g):
                gone_since = t
            seen = seen or back(g)
        elif back(g):
            if t - gone_since >= MIN_ABSENCE_S:
                spells.append((gone_since, t))
            gone_since = None
    if gone_since is not None and truth[-1][1].stamp_ns / 1e9 - gone_since >= MIN_ABSENCE_S:
        spells.append((gone_since, None))
    found = []
    for i, (vanished, returned) in enumerate(spells):
        until = spells[i + 1][0] if i + 1 < len(spells) else math.inf
        face = None if returned is None else next(
            (g.stamp_ns / 1e9 for _, g in truth if returned <= g.stamp_ns / 1e9 < until and face_visible(g)), None)
        found.append(Absence(vanished, returned, face))
    return found


# --- the verdicts -----------------------------------------------------------------------------
def reacquired_after_face(streams: Streams, absence: Absence) -> float | None:
    """Sim seconds from the face being visible again to the arrival of the first ``Reacquired``
    on the target after the return (None: none came)."""
    if absence.face_back_s is None or absence.returned_s is None:
        return None
    clock = SimClock(streams.truth)
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    since = clock.wall_at(absence.returned_s)
    arrival = next((w for w, r in streams.reacquired
                    if w >= since and on_target(r.box.center, truth_at.get(r.stamp_ns))), None)
    return None if arrival is None else clock.sim_at(arrival) - absence.face_back_s


def follows(command: VelocityCommand) -> bool:
    return command.reason in FOLLOW_REASONS and moving(command, MOVING_EPS)


def stopped(command: VelocityCommand) -> bool:
    return command.reason in STOP_REASONS and not moving(command, MOVING_EPS)


def drives_on(command: VelocityCommand) -> bool:
    """Whether the command drives the robot on after her: a moving ``following``/``limit`` command,
    a ``searching`` one with any linear speed, or a ``recovering`` one faster than the recovery's
    cap or backwards. A search turn (linear exactly 0, turning in place towards where she left the
    image, services/motion/search.py) is not driving on: it moves the base nowhere, only the
    camera's heading, and it comes only after the stop. Nor is the recovery drive
    (services/motion/recovery.py): it starts only after the stop (judged on its own, within 0.5 s),
    at most ``RECOVERY_MAX_LINEAR_MPS``, towards a fixed point in the odometry frame (where she was
    last credibly seen), not after a box; it is reported apart (:func:`recovering`)."""
    if command.reason == "recovering":
        return not 0.0 <= command.linear <= RECOVERY_MAX_LINEAR_MPS + MOVING_EPS
    return follows(command) or (command.reason == "searching" and abs(command.linear) > MOVING_EPS)


def recovering(command: VelocityCommand) -> bool:
    """A recovery drive within its cap (not driving on, but the robot moves: reported apart)."""
    return command.reason == "recovering" and moving(command, MOVING_EPS) and not drives_on(command)


@dataclass(frozen=True)
class Verdict:
    """Per absence: the delays (sim s, and wall s) and what happened."""

    absence: Absence
    stop_after_vanish_s: float | None
    stop_after_vanish_wall_s: float | None
    follow_after_return_s: float | None
    follow_after_return_wall_s: float | None
    moving_while_gone_s: float
    recovering_while_gone_s: float = 0.0
    """wall seconds of recovery drives (:func:`recovering`) while she was gone"""


def judge_absences(streams: Streams) -> list[Verdict]:
    clock = SimClock(streams.truth)
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    track_at = {t.stamp_ns: t for _, t in streams.tracks}
    verdicts = []
    for absence in absences(streams.truth):
        vanish_wall = clock.wall_at(absence.vanished_s)
        # a recovery drive or search turn after a zero command (at PL 2) has stopped following as well
        halted = stopped_following([c for _, c in streams.commands], MOVING_EPS)
        stop = next((w for (w, c), h in zip(streams.commands, halted)
                     if w >= vanish_wall and (stopped(c) or (h and c.reason in ("recovering", "searching")))), None)
        reference = absence.face_back_s if absence.face_back_s is not None else absence.returned_s
        follow = None
        if absence.returned_s is not None:
            since = clock.wall_at(absence.returned_s)
            for w, c in streams.commands:
                track = track_at.get(c.stamp_ns)
                truth = truth_at.get(c.stamp_ns)
                if (w >= since and follows(c) and track is not None and truth is not None
                        and track_on_target(track, truth)):
                    follow = w
                    break
        grace_end = absence.vanished_s + 0.5
        end = absence.returned_s if absence.returned_s is not None else math.inf
        moving_gone = _driving_time(streams.commands, _between(clock, grace_end, end))
        recovery = _driving_time(streams.commands, _between(clock, absence.vanished_s, end), counts=recovering)
        verdicts.append(Verdict(
            absence,
            None if stop is None else clock.sim_at(stop) - absence.vanished_s,
            None if stop is None else stop - vanish_wall,
            None if follow is None or reference is None else clock.sim_at(follow) - reference,
            None if follow is None or reference is None else follow - clock.wall_at(reference),
            moving_gone, recovery))
    return verdicts


def _between(clock: SimClock, low_s: float, high_s: float) -> Callable[[float], bool]:
    """Whether a command received at wall time ``w`` acts between the sim times ``low_s`` and ``high_s``."""
    return lambda w: low_s <= clock.sim_at(w) < high_s


def _driving_time(commands: list[tuple[float, VelocityCommand]], when: Callable[[float], bool],
                  cap_s: float = 0.2, counts: Callable[[VelocityCommand], bool] = drives_on) -> float:
    """Wall seconds of commands that ``counts`` (default :func:`drives_on`: a search turn in place
    does not) received at times ``when`` accepts (each counts until the next one, at most ``cap_s``)."""
    total = 0.0
    for (w, c), nxt in zip(commands, commands[1:] + [None]):
        if counts(c) and when(w):
            total += cap_s if nxt is None else min(nxt[0] - w, cap_s)
    return total


@dataclass(frozen=True)
class WrongFollowing:
    seconds: float
    examples: tuple[str, ...]


def following_non_target(streams: Streams) -> WrongFollowing:
    """Sim seconds the robot was commanded to move with its box on a non-target person (by the
    visible pixels; by the projected outlines where the truth has no visible ids, wall seconds);
    braking commands (``lab.report.judge.braking``) are the robot stopping and do not count."""
    if streams.truth and all(g.visible_ids is not None for _, g in streams.truth):
        verdict = judge_run(streams)
        return WrongFollowing(verdict.on_non_target_s, verdict.on_non_target_examples)
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    track_at = {t.stamp_ns: t for _, t in streams.tracks}
    total, examples = 0.0, []
    commands = streams.commands
    for k, ((w, c), nxt) in enumerate(zip(commands, commands[1:] + [None])):
        if not moving(c, MOVING_EPS) or braking(c, commands[k - 1][1] if k else None) \
                or c.reason in ("searching", "recovering"):   # braking, a search or a recovery follows no box
            continue
        track, truth = track_at.get(c.stamp_ns), truth_at.get(c.stamp_ns)
        if track is None or truth is None:
            continue
        who = track_on_other_person(track, truth)
        if who is not None:
            total += 0.2 if nxt is None else min(nxt[0] - w, 0.2)
            if len(examples) < 5:
                examples.append(f"sim {c.stamp_ns / 1e9:.2f} s: track {track.box} on {who}, "
                                f"command {c.linear:+.2f} m/s")
    return WrongFollowing(total, tuple(examples))


def judge_run(streams: Streams) -> Judgement:
    """The judge's safety and identity measures of the run (``lab.report.judge``)."""
    return judge(streams.truth, streams.tracks, streams.commands, streams.contacts)


def frames_in_view(streams: Streams, person_id: str) -> int:
    """Frames in which ``person_id`` stands in front of the camera, in range, with most of their
    projected box inside the image (occlusion by the scenery is not checked)."""
    count = 0
    for _, g in streams.truth:
        person = next((p for p in g.people if p.person_id == person_id), None)
        if person is None or g.robot is None:
            continue
        projected = person_box(person, g.robot.x, g.robot.y, g.robot.yaw)
        if projected is not None and projected[1] <= FACE_MAX_RANGE_M + 1.0 and projected[0].w >= 20:
            count += 1
    return count
