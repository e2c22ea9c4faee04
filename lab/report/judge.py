"""The closed-loop judge's safety and identity measures, in sim time (pure).

Shared by the report (``lab.report.metrics``, what ``./run demo`` prints) and the closed-loop
tests (``tests.closed_loop.analysis``). Definitions (docs/closed_loop.md, "The judge"):

* **Whom the box is on** (:func:`box_subject`): the person whose *visible* pixels lie under the
  box centre (the simulator's ``GroundTruth.visible_ids``; the 3 x 3 cells around it when the
  centre falls on scenery), at a matching depth: when that is a bystander but the track's depth
  is hers and not his, the box measures her (he only passes partly in front of it).
* **Time** is sim time: frame ``k`` lasts until frame ``k + 1`` (at most ``MAX_FRAME_S``) and the
  robot does what the newest command received before frame ``k + 1`` says
  (:func:`commands_in_effect`). In lockstep a command answers its frame before the next one.
* **Out of view**: no box, or less than ``GONE_FRACTION`` of her unoccluded; **in view**: a box
  and at least ``BACK_FRACTION`` visible.
* **Collision**: a bump of the simulated base's bumper (``BaseContact``), contact time the frames
  it touched anything. **FollowBench success**: no collision and never out of view longer than
  ``FOLLOWBENCH_MAX_OUT_OF_VIEW_S``. Of her longest spell out of view, the judge also gives the
  time her body axis lay *outside the camera's horizontal field of view* (:func:`outside_fov`):
  what turning could have kept in view; the rest of the spell she was inside it, hidden by the
  scene or a person from where the robot stood. Success itself counts every frame out of view,
  as the definition says (docs/closed_loop.md, "FollowBench success").
* **Personal zone**: her true distance (robot centre to body axis) within ``PERSONAL_ZONE_M``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shared.geometry import CameraMount, PlanarPoint, base_to_camera, kinect_intrinsics, map_to_robot
from shared.schemas import BaseContact, GroundTruth, PersonState, TargetTrack, VelocityCommand

GONE_FRACTION = 0.1
BACK_FRACTION = 0.5
MAX_FRAME_S = 0.2
MOVING_EPS = 1e-3
STOP_REASONS = ("stopped-lost", "stopped-stale")
DEPTH_AGREEMENT_M = 0.5
"""A track's depth (+ ``BEHIND_SURFACE_M``) within this of a person's body-axis depth is theirs."""
BEHIND_SURFACE_M = 0.1
CHEST_HEIGHT_M = 1.2
FOLLOWBENCH_MAX_OUT_OF_VIEW_S = 5.0
PERSONAL_ZONE_M = (0.45, 1.2)
DEFAULT_MOUNT = CameraMount()
_K = kinect_intrinsics()
HALF_FOV_RAD = math.atan2(_K.width / 2.0, _K.fx)
"""The simulated camera's half horizontal field of view (0.51 rad)."""


def moving(command: VelocityCommand) -> bool:
    return abs(command.linear) > MOVING_EPS or abs(command.angular) > MOVING_EPS


def stopped(command: VelocityCommand) -> bool:
    return command.reason in STOP_REASONS and not moving(command)


def braking(command: VelocityCommand, before: VelocityCommand | None) -> bool:
    """A stop command that only slows the base: neither speed grows in size or changes sign
    from ``before`` (the command received just before it; without one, only a standstill)."""
    if command.reason not in STOP_REASONS:
        return False
    if before is None:
        return not moving(command)
    return all(abs(new) <= abs(old) + MOVING_EPS and new * old >= 0.0
               for new, old in ((command.linear, before.linear), (command.angular, before.angular)))


def gone(truth: GroundTruth) -> bool:
    return truth.target_box is None or truth.visible_fraction < GONE_FRACTION


def in_view(truth: GroundTruth) -> bool:
    return truth.target_box is not None and truth.visible_fraction >= BACK_FRACTION


def true_distance(truth: GroundTruth) -> float | None:
    target = next((p for p in truth.people if p.is_target), None)
    if truth.robot is None or target is None:
        return None
    return math.hypot(target.x - truth.robot.x, target.y - truth.robot.y)


def camera_depth(person: PersonState, truth: GroundTruth, mount: CameraMount) -> float | None:
    """Optical-axis depth of the person's body axis at chest height (None without the robot pose)."""
    if truth.robot is None:
        return None
    r = truth.robot
    axis = map_to_robot(PlanarPoint(person.x, person.y), r.x, r.y, r.yaw)
    return float(base_to_camera(np.array([[axis.x, axis.y, CHEST_HEIGHT_M]]), mount)[0, 2])


def outside_fov(truth: GroundTruth, mount: CameraMount = DEFAULT_MOUNT) -> bool | None:
    """Whether her body axis lies outside the camera's horizontal field of view (None without the
    robot pose or her state)."""
    target = next((p for p in truth.people if p.is_target), None)
    if truth.robot is None or target is None:
        return None
    r = truth.robot
    axis = map_to_robot(PlanarPoint(target.x, target.y), r.x, r.y, r.yaw)
    return abs(math.atan2(axis.y - mount.left_m, axis.x - mount.forward_m)) > HALF_FOV_RAD


def _visible_index(truth: GroundTruth, u: float, v: float) -> int | None:
    ids = truth.visible_ids
    assert ids is not None
    index = ids.person_at(u, v)
    if index is not None:
        return index
    step = ids.step_px
    around = [ids.person_at(u + du * step, v + dv * step) for du in (-1, 0, 1) for dv in (-1, 0, 1)]
    found = [i for i in around if i is not None]
    return max(set(found), key=found.count) if found else None


def box_subject(track: TargetTrack, truth: GroundTruth | None,
                mount: CameraMount = DEFAULT_MOUNT) -> str | None:
    """``target``, a bystander's ``person_id``, ``background``, or None when the truth carries no
    visible ids (a dataset, an older recording: the caller falls back to its own rule)."""
    if truth is None or truth.visible_ids is None:
        return None
    index = _visible_index(truth, *track.center)
    if index is None or index >= len(truth.people):
        return "background"
    person = truth.people[index]
    if person.is_target:
        return "target"
    target = next((p for p in truth.people if p.is_target), None)
    if track.depth_m > 0 and target is not None:
        seen = track.depth_m + BEHIND_SURFACE_M
        his, hers = camera_depth(person, truth, mount), camera_depth(target, truth, mount)
        if his is not None and hers is not None and abs(seen - his) > DEPTH_AGREEMENT_M \
                and abs(seen - hers) <= DEPTH_AGREEMENT_M:
            return "target"
    return person.person_id


# --- sim time -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Frame:
    """One ground-truth frame, its sim time, its length and the command in effect during it."""

    time_s: float
    length_s: float
    truth: GroundTruth
    command: VelocityCommand | None
    before: VelocityCommand | None = None
    """the command received just before ``command``"""


def commands_in_effect(truth: Sequence[tuple[float, GroundTruth]],
                       commands: Sequence[tuple[float, VelocityCommand]]) -> list[Frame]:
    """Frames in receive order; (receive time, message) pairs on one host clock (any unit)."""
    arrivals = [t for t, _ in commands]
    frames = []
    for k, (arrived, g) in enumerate(truth):
        until = truth[k + 1][0] if k + 1 < len(truth) else _end_of_last_frame(arrived, g, commands)
        i = bisect.bisect_left(arrivals, until) - 1
        now = g.stamp_ns / 1e9
        length = MAX_FRAME_S if k + 1 == len(truth) else min(truth[k + 1][1].stamp_ns / 1e9 - now, MAX_FRAME_S)
        frames.append(Frame(now, max(length, 0.0), g, commands[i][1] if i >= 0 else None,
                            commands[i - 1][1] if i >= 1 else None))
    return frames


def _end_of_last_frame(arrived: float, last: GroundTruth, commands: Sequence[tuple[float, VelocityCommand]]) -> float:
    """The last frame is judged by its answer (the first command on its track or a later one), not by
    what came after the run ended: a stale stop while the services shut down comes at a wall-clock
    moment, so two lockstep runs of one seed differed by it. Without an answer, by what came before it."""
    answer = next((t for t, c in commands if t >= arrived and c.stamp_ns >= last.stamp_ns), None)
    return arrived if answer is None else math.nextafter(answer, math.inf)


def spells(frames: Sequence[Frame], when: list[bool]) -> list[tuple[float, float]]:
    """(start, length) in sim s of each run of consecutive frames where ``when`` holds."""
    found: list[tuple[float, float]] = []
    start: float | None = None
    total = 0.0
    for frame, flag in zip(frames, when):
        if flag:
            start = frame.time_s if start is None else start
            total += frame.length_s
        elif start is not None:
            found.append((start, total))
            start, total = None, 0.0
    if start is not None:
        found.append((start, total))
    return found


def _outside_fov_in_longest(frames: Sequence[Frame], mount: CameraMount) -> float:
    """Sim s outside the field of view within the longest run of frames out of view."""
    best, best_outside, length, outside = 0.0, 0.0, 0.0, 0.0
    for f in frames:
        if not gone(f.truth):
            length, outside = 0.0, 0.0
            continue
        length += f.length_s
        outside += f.length_s if outside_fov(f.truth, mount) else 0.0
        if length > best:
            best, best_outside = length, outside
    return best_outside


@dataclass(frozen=True)
class Judgement:
    """What the judge sees in one run (sim seconds)."""

    on_non_target_s: float
    """commanded to move while the box lay on a bystander (:func:`box_subject`), braking apart"""
    on_non_target_examples: tuple[str, ...]
    braking_on_non_target_s: float
    """commanded to brake (:func:`braking`) while the box lay on a bystander: stopping, not following"""
    standing_in_view_s: float
    """commanded to stand (a stop reason) while she was in view"""
    longest_standing_in_view_s: float
    longest_out_of_view_s: float
    longest_out_outside_fov_s: float
    """of the longest spell out of view, the time her body axis lay outside the field of view"""
    personal_zone_s: float
    collisions: int | None
    contact_s: float | None
    min_clearance_m: float | None
    """robot edge to the nearest obstacle or bystander, over the run"""
    followbench_success: bool | None
    """None without the bumper's stream (a real robot's recording)"""


def judge(truth: Sequence[tuple[float, GroundTruth]], tracks: Sequence[tuple[float, TargetTrack]],
          commands: Sequence[tuple[float, VelocityCommand]], contacts: Sequence[tuple[float, BaseContact]] = (),
          mount: CameraMount = DEFAULT_MOUNT) -> Judgement:
    frames = commands_in_effect(truth, commands)
    track_at = {t.stamp_ns: t for _, t in tracks}
    truth_at = {g.stamp_ns: g for _, g in truth}   # a box is judged on the frame it was found in
    wrong, brake, examples = 0.0, 0.0, list[str]()
    for f in frames:
        c = f.command
        track = None if c is None else track_at.get(c.stamp_ns)
        if c is None or track is None or not moving(c) or c.reason in ("searching", "recovering"):
            continue   # a search turn (linear 0, at PL 2) or a recovery drive (to her last spot) follows no box
        who = box_subject(track, truth_at.get(c.stamp_ns), mount)
        if who not in (None, "target", "background"):
            if braking(c, f.before):
                brake += f.length_s
                continue
            wrong += f.length_s
            if len(examples) < 5:
                examples.append(f"sim {f.time_s:.2f} s: box {track.box} (track of {c.stamp_ns / 1e9:.2f} s) "
                                f"on {who}, command {c.linear:+.2f} m/s {c.angular:+.2f} rad/s")
    standing = [in_view(f.truth) and f.command is not None and stopped(f.command) for f in frames]
    stand_spells = spells(frames, standing)
    out_spells = spells(frames, [gone(f.truth) for f in frames])
    zone = sum(f.length_s for f in frames
               if (d := true_distance(f.truth)) is not None and PERSONAL_ZONE_M[0] <= d <= PERSONAL_ZONE_M[1])
    last = contacts[-1][1] if contacts else None
    clearances = [c.clearance_m for _, c in contacts if c.clearance_m is not None]
    longest_out = max((length for _, length in out_spells), default=0.0)
    outside = _outside_fov_in_longest(frames, mount)
    success = None if last is None else (last.bumps == 0 and last.contact_s == 0.0
                                         and longest_out <= FOLLOWBENCH_MAX_OUT_OF_VIEW_S)
    return Judgement(
        on_non_target_s=wrong, on_non_target_examples=tuple(examples), braking_on_non_target_s=brake,
        standing_in_view_s=sum(length for _, length in stand_spells),
        longest_standing_in_view_s=max((length for _, length in stand_spells), default=0.0),
        longest_out_of_view_s=longest_out, longest_out_outside_fov_s=outside,
        personal_zone_s=zone,
        collisions=None if last is None else last.bumps, contact_s=None if last is None else last.contact_s,
        min_clearance_m=min(clearances) if clearances else None, followbench_success=success)

