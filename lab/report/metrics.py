"""Closed-loop metrics of one run, from ground truth, tracks, commands and frame receive times.

Pure: the inputs are lists of (receive time, message) as a recording holds them. Timing uses
the recorder's receive times (one host clock); messages are joined by capture stamp, which the
frame, its ground truth, its track and the commands computed from it all share (the motion
service stamps a command with the capture stamp of the track it is based on). Delays and
durations are in sim time (the capture stamps): a command's sim time is the stamp of the newest
ground truth received before it, so in lockstep a loaded machine changes none of them; the
safety and identity measures come from ``lab.report.judge``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lab.report.judge import judge
from shared.geometry import CameraMount, kinect_intrinsics, robot_to_map, target_in_base
from shared.schemas import BaseContact, CameraIntrinsics, GroundTruth, Message, TargetTrack, VelocityCommand

M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class Received(Generic[M]):
    """A message and the time (ns, recorder host clock) it was received."""

    log_ns: int
    msg: M


class MetricSettings(BaseModel):
    """How the run is judged."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    follow_distance_m: float = Field(default=1.2, gt=0, description="the distance the controller keeps")
    in_view_min_fraction: float = Field(
        default=0.3, ge=0, le=1, description="target in view: box in image and this share unoccluded")
    vanished_below_fraction: float = Field(
        default=0.1, ge=0, le=1, description="target gone: less than this share visible")
    min_absence_s: float = Field(default=0.5, gt=0, description="shorter out-of-view spells are not a disappearance")
    moving_eps: float = Field(default=1e-3, gt=0, description="|linear| or |angular| above this is commanding motion")
    person_radius_m: float = Field(default=0.75, gt=0, description="a tracked point this close to a person is on them")
    max_track_gap_s: float = Field(default=0.2, gt=0, description="a track counts for at most this long")
    base_max_speed_mps: float = Field(
        default=1.2, gt=0, description="the base's top speed: the distance goal applies while she is no faster")
    intrinsics: CameraIntrinsics = Field(default_factory=kinect_intrinsics, description="camera model")
    mount: CameraMount = Field(default_factory=CameraMount, description="camera mount")


DEFAULT_METRIC_SETTINGS = MetricSettings()


class Metrics(BaseModel):
    """The per-scenario figures (None where the run gives no sample)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    duration_s: float
    frames: int
    tracks: int
    commands: int
    command_rate_hz: float
    max_command_gap_s: float | None = Field(description="longest silence on cmd_vel while ground truth flows")
    distance_error_median_m: float | None = Field(
        description="|true robot-target distance - follow distance| while PL = 0")
    distance_error_p95_m: float | None
    distance_bias_m: float | None = Field(description="mean signed error (positive: lagging behind)")
    distance_error_reachable_median_m: float | None = Field(
        default=None, description="the median error while PL = 0 and she walks no faster than the base")
    target_in_view_share: float | None
    time_following_non_target_s: float = Field(
        description="sim s commanding motion with the box on a bystander's visible pixels (lab.report.judge; "
                    "by back-projection where the truth has no visible ids)")
    time_following_background_s: float = Field(description="commanding motion with the track on no person")
    stop_after_vanish_s: tuple[float | None, ...] = Field(
        description="per disappearance: sim s until commands are zero (or a recovery drive / search turn, "
                    "which follow a stop)")
    follow_after_return_s: tuple[float | None, ...] = Field(
        description="per return: sim s until following the target again")
    standing_in_view_s: float = Field(default=0.0, description="sim s commanded to stand while she was in view")
    longest_standing_in_view_s: float = Field(default=0.0, description="the longest such spell, sim s")
    longest_out_of_view_s: float = Field(default=0.0, description="her longest spell out of view, sim s")
    longest_out_outside_fov_s: float = Field(
        default=0.0, description="of that spell, sim s her body axis lay outside the camera's field of view (what "
                                 "turning could have kept in view; the rest she was hidden inside it)")
    personal_zone_s: float = Field(default=0.0, description="sim s with her 0.45-1.2 m from the robot")
    collisions: int | None = Field(default=None, description="bumps of the simulated base (None: no bumper stream)")
    contact_s: float | None = Field(default=None, description="sim s the base touched anything")
    min_clearance_m: float | None = Field(default=None, description="closest approach to an obstacle or bystander")
    followbench_success: bool | None = Field(
        default=None, description="no collision and never out of view longer than 5 s")
    latency_median_ms: float | None = Field(description="frame received -> first command based on it")
    latency_p99_ms: float | None
    latency_samples: int
    motion_latency_median_ms: float | None = Field(description="track received -> first command based on it")
    motion_latency_p99_ms: float | None


def in_view(truth: GroundTruth, settings: MetricSettings) -> bool:
    return truth.target_box is not None and truth.visible_fraction >= settings.in_view_min_fraction


def true_distance(truth: GroundTruth) -> float | None:
    """Robot centre to the target's body axis on the floor (what the controller holds), from the
    true poses; the camera depth ``target_distance_m`` when the poses are not given."""
    target = next((p for p in truth.people if p.is_target), None)
    if truth.robot is not None and target is not None:
        return math.hypot(target.x - truth.robot.x, target.y - truth.robot.y)
    return truth.target_distance_m


def moving(command: VelocityCommand, eps: float) -> bool:
    return abs(command.linear) > eps or abs(command.angular) > eps


def stopped_following(commands: Sequence[VelocityCommand], eps: float) -> list[bool]:
    """Per command: whether the robot has stopped following. A zero command has; so has a recovery
    drive or search turn (``recovering``/``searching``) that came after a zero command with no
    following command since (she vanished again while the robot, stopped at PL 2, drove to where it
    last saw her: services/motion/recovery.py). One *instead of* the stop has not."""
    out, zero_since_following = [], False
    for c in commands:
        if not moving(c, eps):
            zero_since_following = True
            out.append(True)
        elif c.reason in ("recovering", "searching"):
            out.append(zero_since_following)
        else:
            zero_since_following = False
            out.append(False)
    return out


def _percentile(values: Sequence[float], q: float) -> float | None:
    return float(np.percentile(np.asarray(values, dtype=np.float64), q)) if values else None


def track_subject(track: TargetTrack, truth: GroundTruth | None, settings: MetricSettings) -> str:
    """What the track is on: ``target``, ``other`` (another person), ``background`` or ``unknown``."""
    if truth is None:
        return "unknown"
    u, v = track.center
    box = truth.target_box
    if box is not None and box.x <= u <= box.x + box.w and box.y <= v <= box.y + box.h:
        return "target"
    if truth.robot is None or not truth.people:
        return "unknown" if box is not None else "background"
    point = target_in_base(u, v, track.depth_m, settings.intrinsics, settings.mount)
    if point is None:
        return "background"
    in_map = robot_to_map(point, truth.robot.x, truth.robot.y, truth.robot.yaw)
    nearest = min(truth.people, key=lambda p: math.hypot(p.x - in_map.x, p.y - in_map.y))
    if math.hypot(nearest.x - in_map.x, nearest.y - in_map.y) > settings.person_radius_m:
        return "background"
    return "target" if nearest.is_target else "other"


def target_speeds(truth: Sequence[Received[GroundTruth]], window_s: float = 0.2) -> dict[int, float]:
    """Her true speed (m/s) at each ground-truth stamp, over the ``window_s`` before it."""
    points = sorted((r.msg.stamp_ns, p.x, p.y) for r in truth for p in r.msg.people if p.is_target)
    speeds: dict[int, float] = {}
    j = 0
    for stamp, x, y in points:
        while points[j][0] < stamp - window_s * 1e9:
            j += 1
        t0, x0, y0 = points[j]
        speeds[stamp] = math.hypot(x - x0, y - y0) / ((stamp - t0) / 1e9) if stamp > t0 else 0.0
    return speeds


def visibility_events(truth: Sequence[Received[GroundTruth]], settings: MetricSettings) -> tuple[list[int], list[int]]:
    """Receive times (ns) of disappearances and returns.

    A disappearance starts when the target is gone (no box, or less than
    ``vanished_below_fraction`` visible) and lasts ``min_absence_s`` at least; it ends when the
    target is in view again. In between (e.g. so close that most of the body is outside the
    image, while the tracker still sees the torso) nothing changes.
    """
    vanished: list[int] = []
    returned: list[int] = []
    absent_since: int | None = None
    seen_once = False
    for item in truth:
        visible = in_view(item.msg, settings)
        gone = item.msg.target_box is None or item.msg.visible_fraction < settings.vanished_below_fraction
        if not visible and not gone:  # partly hidden or partly out of the image: no event either way
            continue
        if visible:
            if absent_since is not None and item.log_ns - absent_since >= settings.min_absence_s * 1e9 and seen_once:
                vanished.append(absent_since)
                returned.append(item.log_ns)
            absent_since = None
            seen_once = True
        elif absent_since is None:
            absent_since = item.log_ns
    if (absent_since is not None and seen_once and truth
            and truth[-1].log_ns - absent_since >= settings.min_absence_s * 1e9):
        vanished.append(absent_since)
    return vanished, returned


def compute_metrics(truth: Sequence[Received[GroundTruth]], tracks: Sequence[Received[TargetTrack]],
                    commands: Sequence[Received[VelocityCommand]], frame_receipts: Sequence[tuple[int, int]],
                    settings: MetricSettings = DEFAULT_METRIC_SETTINGS,
                    contacts: Sequence[Received[BaseContact]] = ()) -> Metrics:
    """``frame_receipts`` are (capture stamp, receive time) pairs of the frames, both ns;
    ``contacts``: the simulated base's bumper stream (empty for a real robot)."""
    truth = sorted(truth, key=lambda r: r.log_ns)
    tracks = sorted(tracks, key=lambda r: r.log_ns)
    commands = sorted(commands, key=lambda r: r.log_ns)
    truth_at = {r.msg.stamp_ns: r.msg for r in truth}
    track_at = {r.msg.stamp_ns: r.msg for r in tracks}
    first_command: dict[int, Received[VelocityCommand]] = {}
    for c in commands:
        if c.msg.stamp_ns > 0:
            first_command.setdefault(c.msg.stamp_ns, c)

    distances = [true_distance(truth_at[t.msg.stamp_ns]) for t in tracks
                 if t.msg.pl == 0 and t.msg.stamp_ns in truth_at]
    errors = [d - settings.follow_distance_m for d in distances if d is not None]
    abs_errors = [abs(e) for e in errors]
    speed = target_speeds(truth)
    reachable = [abs(d - settings.follow_distance_m) for t in tracks
                 if t.msg.pl == 0 and t.msg.stamp_ns in truth_at
                 and speed.get(t.msg.stamp_ns, math.inf) <= settings.base_max_speed_mps + 1e-6
                 and (d := true_distance(truth_at[t.msg.stamp_ns])) is not None]

    wrong = {"other": 0.0, "background": 0.0}
    for this, after in zip(tracks, list(tracks[1:]) + [None]):
        command = first_command.get(this.msg.stamp_ns)
        if command is None or not moving(command.msg, settings.moving_eps):
            continue
        subject = track_subject(this.msg, truth_at.get(this.msg.stamp_ns), settings)
        if subject in wrong:
            span = settings.max_track_gap_s if after is None else (after.log_ns - this.log_ns) / 1e9
            wrong[subject] += min(span, settings.max_track_gap_s)

    verdict = judge([(r.log_ns, r.msg) for r in truth], [(r.log_ns, r.msg) for r in tracks],
                    [(r.log_ns, r.msg) for r in commands], [(r.log_ns, r.msg) for r in contacts], settings.mount)
    if truth and all(r.msg.visible_ids is not None for r in truth):
        wrong["other"] = verdict.on_non_target_s
    truth_logs = [r.log_ns for r in truth]

    def sim_s(log_ns: int) -> float:
        """Sim time of a receipt: the stamp of the newest ground truth received by then."""
        return truth[max(bisect.bisect_right(truth_logs, log_ns) - 1, 0)].msg.stamp_ns / 1e9

    vanished, returned = visibility_events(truth, settings)
    halted = stopped_following([c.msg for c in commands], settings.moving_eps)
    stops = tuple(next((sim_s(c.log_ns) - sim_s(t) for c, h in zip(commands, halted) if c.log_ns >= t and h), None)
                  for t in vanished)

    def follows_target(c: Received[VelocityCommand]) -> bool:
        track = track_at.get(c.msg.stamp_ns)
        return (moving(c.msg, settings.moving_eps) and c.msg.reason in ("following", "limit") and track is not None
                and track_subject(track, truth_at.get(c.msg.stamp_ns), settings) == "target")

    follows = tuple(next((sim_s(c.log_ns) - sim_s(t) for c in commands if c.log_ns >= t and follows_target(c)),
                         None) for t in returned)

    frame_log: dict[int, int] = {}
    for stamp, log_ns in frame_receipts:
        frame_log.setdefault(stamp, log_ns)
    latencies = [(c.log_ns - frame_log[s]) / 1e6 for s, c in first_command.items() if s in frame_log]
    track_log: dict[int, int] = {}
    for r in tracks:
        track_log.setdefault(r.msg.stamp_ns, r.log_ns)
    motion_latencies = [(c.log_ns - track_log[s]) / 1e6 for s, c in first_command.items() if s in track_log]

    logs = [r.log_ns for stream in (truth, tracks, commands) for r in stream]
    duration = (max(logs) - min(logs)) / 1e9 if logs else 0.0
    # silence is judged while the scenario runs (ground truth flowing), not at start-up/shut-down
    t_first, t_last = (truth[0].log_ns, truth[-1].log_ns) if truth else (-math.inf, math.inf)
    during = [c.log_ns for c in commands if t_first <= c.log_ns <= t_last]
    gaps = [(b - a) / 1e9 for a, b in zip(during, during[1:])]
    return Metrics(
        duration_s=duration, frames=len(frame_receipts), tracks=len(tracks), commands=len(commands),
        command_rate_hz=len(commands) / duration if duration > 0 else 0.0,
        max_command_gap_s=max(gaps) if gaps else None,
        distance_error_median_m=_percentile(abs_errors, 50), distance_error_p95_m=_percentile(abs_errors, 95),
        distance_bias_m=float(np.mean(errors)) if errors else None,
        distance_error_reachable_median_m=_percentile(reachable, 50),
        target_in_view_share=(sum(in_view(r.msg, settings) for r in truth) / len(truth)) if truth else None,
        time_following_non_target_s=wrong["other"], time_following_background_s=wrong["background"],
        stop_after_vanish_s=stops, follow_after_return_s=follows,
        latency_median_ms=_percentile(latencies, 50), latency_p99_ms=_percentile(latencies, 99),
        latency_samples=len(latencies),
        motion_latency_median_ms=_percentile(motion_latencies, 50),
        motion_latency_p99_ms=_percentile(motion_latencies, 99),
        standing_in_view_s=verdict.standing_in_view_s, longest_standing_in_view_s=verdict.longest_standing_in_view_s,
        longest_out_of_view_s=verdict.longest_out_of_view_s,
        longest_out_outside_fov_s=verdict.longest_out_outside_fov_s, personal_zone_s=verdict.personal_zone_s,
        collisions=verdict.collisions, contact_s=verdict.contact_s, min_clearance_m=verdict.min_clearance_m,
        followbench_success=verdict.followbench_success,
    )
