"""Closed-loop metrics on a scripted run with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from lab.report.metrics import MetricSettings, Received, compute_metrics, track_subject, visibility_events
from shared.geometry import CameraMount, base_to_camera, kinect_intrinsics, project
from shared.schemas import Box, GroundTruth, PersonState, RobotPose, TargetTrack, VelocityCommand

K, MOUNT = kinect_intrinsics(), CameraMount()
FPS = 30
ROBOT = RobotPose(stamp_ns=0, seq=0, x=1.2, y=0.0, yaw=0.0, source="truth")
TARGET_XY, OTHER_XY = (1.4, 0.0), (2.5, -1.0)
VANISH, RETURN, REFOLLOW = 3.0, 5.0, 6.0
DISTRACT = (7.0, 7.5)


def pixel_of(xy: tuple[float, float]) -> tuple[float, float, float]:
    optical = base_to_camera(np.array([xy[0], xy[1], 1.3]), MOUNT)
    u, v = project(optical, K)
    return float(u), float(v), float(optical[2])


def scripted_run() -> tuple[list, list, list, list]:
    truth, tracks, commands, frames = [], [], [], []
    tu, tv, tz = pixel_of(TARGET_XY)
    ou, ov, oz = pixel_of(OTHER_XY)
    seq = 0
    for i in range(10 * FPS):
        t = i / FPS
        stamp = int(round((t + 1.0) * 1e9))  # capture clock; stamp 0 means "no track yet"
        log = stamp + 1_000_000_000  # the recorder's clock is offset from the capture clock
        visible = not VANISH <= t < RETURN
        box = Box(x=tu - 40, y=tv - 80, w=80, h=300) if visible else None
        target_x = 2.0 + 1.2 if RETURN <= t < REFOLLOW else 1.3 + 1.2  # the robot stands at x = 1.2
        people = (PersonState(person_id="t", x=target_x, y=0.0, yaw=0.0, is_target=True),
                  PersonState(person_id="d", x=OTHER_XY[0] + 1.2, y=OTHER_XY[1], yaw=0.0, is_target=False))
        truth.append(Received(log + 2_000_000, GroundTruth(
            stamp_ns=stamp, seq=i, frame_seq=i, target_box=box, visible_fraction=1.0 if visible else 0.0,
            target_distance_m=9.9, people=people, robot=ROBOT)))  # camera depth: not what is judged
        frames.append((stamp, log + 5_000_000))
        on_other = DISTRACT[0] <= t < DISTRACT[1]
        pl = 0 if (t < VANISH + 0.1 or t >= RETURN + 0.5) else 1
        u, v, z = (ou, ov, oz) if on_other else (tu, tv, tz)
        tracks.append(Received(log + 20_000_000, TargetTrack(
            stamp_ns=stamp, seq=i, frame_seq=i, track_id=1, box=Box(x=u - 30, y=v - 50, w=60, h=100),
            center=(u, v), depth_m=z, psr=10.0, psr_aver=10.0, pl=pl, learned=pl == 0, latency_ms=15.0)))
        moving = t < VANISH + 0.3 or t >= REFOLLOW
        seq += 1
        commands.append(Received(log + 22_000_000, VelocityCommand(
            stamp_ns=stamp, seq=seq, linear=0.5 if moving else 0.0, angular=0.0,
            reason="following" if moving else "stopped-lost")))
        seq += 1  # a heartbeat repeating the stamp must not count as another latency sample
        commands.append(Received(log + 30_000_000, VelocityCommand(
            stamp_ns=stamp, seq=seq, linear=0.5 if moving else 0.0, angular=0.0,
            reason="following" if moving else "stopped-lost")))
    return truth, tracks, commands, frames


def test_scripted_run_gives_the_known_figures() -> None:
    truth, tracks, commands, frames = scripted_run()
    m = compute_metrics(truth, tracks, commands, frames, MetricSettings())
    assert m.distance_error_median_m == pytest.approx(0.1)
    assert m.distance_error_p95_m == pytest.approx(0.8)  # the 2.0 m stretch after the return
    assert m.target_in_view_share == pytest.approx(8.0 / 10.0, abs=0.01)
    assert m.time_following_non_target_s == pytest.approx(0.5, abs=1.5 / FPS)
    assert m.time_following_background_s == 0.0
    assert len(m.stop_after_vanish_s) == 1 and m.stop_after_vanish_s[0] == pytest.approx(0.3 + 0.028, abs=1.5 / FPS)
    assert len(m.follow_after_return_s) == 1
    assert m.follow_after_return_s[0] == pytest.approx(REFOLLOW - RETURN + 0.020, abs=1.5 / FPS)
    assert m.latency_median_ms == pytest.approx(17.0) and m.latency_p99_ms == pytest.approx(17.0)
    assert m.latency_samples == 10 * FPS
    assert m.motion_latency_median_ms == pytest.approx(2.0) and m.motion_latency_p99_ms == pytest.approx(2.0)
    assert m.command_rate_hz == pytest.approx(2 * FPS, rel=0.02)


def test_never_following_again_and_never_stopping_are_reported_as_none() -> None:
    truth, tracks, commands, frames = scripted_run()
    cut = [c for c in commands if c.log_ns < 2e9 + VANISH * 1e9]  # commands die before the vanish
    m = compute_metrics(truth, tracks, cut, frames)
    assert m.stop_after_vanish_s == (None,) and m.follow_after_return_s == (None,)


def test_a_recovery_drive_under_way_when_she_vanishes_is_already_stopped_following() -> None:
    """She vanishes while the robot, stopped before at PL 2, drives slowly to where it last saw her
    (services/motion/recovery.py): it is not following her, so the stop is at once; a following
    command there is not."""
    truth, tracks, commands, frames = scripted_run()
    vanish_log = 2e9 + VANISH * 1e9
    def during(reason: str) -> list:
        """A zero command 0.4-0.2 s before she vanishes (the stop at PL 2), then ``reason`` at 0.2 m/s."""
        out = []
        for c in commands:
            if vanish_log - 0.4e9 <= c.log_ns < vanish_log - 0.2e9:
                c = Received(c.log_ns, c.msg.model_copy(update={"linear": 0.0, "reason": "stopped-lost"}))
            elif vanish_log - 0.2e9 <= c.log_ns < vanish_log + 1.0e9:
                c = Received(c.log_ns, c.msg.model_copy(update={"linear": 0.2, "reason": reason}))
            out.append(c)
        return out
    m = compute_metrics(truth, tracks, during("recovering"), frames)
    assert m.stop_after_vanish_s[0] == pytest.approx(0.0, abs=1.5 / FPS)
    late = compute_metrics(truth, tracks, during("following"), frames)
    assert late.stop_after_vanish_s[0] > 0.9
    # a recovery drive straight after following, with no zero command between, is no stop
    instead = [Received(c.log_ns, c.msg.model_copy(update={"reason": "recovering"})) if c.msg.linear == 0.5
               and vanish_log - 0.5e9 <= c.log_ns else c for c in commands]
    assert compute_metrics(truth, tracks, instead, frames).stop_after_vanish_s[0] > 0.25


def test_without_frames_there_is_no_latency_figure() -> None:
    truth, tracks, commands, _ = scripted_run()
    m = compute_metrics(truth, tracks, commands, [])
    assert m.latency_median_ms is None and m.latency_samples == 0


def test_short_occlusions_are_not_disappearances() -> None:
    s = MetricSettings()
    box = Box(x=1, y=1, w=10, h=10)
    run = [Received(int(i * 1e8), GroundTruth(stamp_ns=i, seq=i, frame_seq=i, target_box=None if 5 <= i < 8 else box,
                                              visible_fraction=1.0)) for i in range(20)]
    assert visibility_events(run, s) == ([], [])
    run = [Received(int(i * 1e8), GroundTruth(stamp_ns=i, seq=i, frame_seq=i, target_box=None if i >= 5 else box,
                                              visible_fraction=1.0)) for i in range(20)]
    assert visibility_events(run, s) == ([int(5e8)], [])


def test_track_subject_without_people_falls_back_to_the_box() -> None:
    s = MetricSettings()
    track = TargetTrack(stamp_ns=1, seq=1, frame_seq=1, track_id=1, box=Box(x=0, y=0, w=10, h=10), center=(5.0, 5.0),
                        depth_m=2.0, psr=1.0, psr_aver=1.0, pl=0, learned=True, latency_ms=1.0)
    gt = GroundTruth(stamp_ns=1, seq=1, frame_seq=1, target_box=Box(x=0, y=0, w=20, h=20), visible_fraction=1.0)
    assert track_subject(track, gt, s) == "target"
    assert track_subject(track, gt.model_copy(update={"target_box": None}), s) == "background"
    assert track_subject(track, None, s) == "unknown"


def test_without_true_poses_the_camera_depth_is_the_distance() -> None:
    truth, tracks, commands, frames = scripted_run()
    bare = [Received(r.log_ns, r.msg.model_copy(update={"robot": None, "target_distance_m": 1.5})) for r in truth]
    m = compute_metrics(bare, tracks, commands, frames)
    assert m.distance_error_median_m == pytest.approx(0.3)


def test_a_target_mostly_outside_the_image_has_not_vanished() -> None:
    s = MetricSettings()
    box = Box(x=1, y=1, w=10, h=10)

    def run(fraction_in_middle: float) -> list:
        return [Received(int(i * 1e8), GroundTruth(stamp_ns=i, seq=i, frame_seq=i, target_box=box,
                                                   visible_fraction=fraction_in_middle if 5 <= i < 15 else 1.0))
                for i in range(20)]

    assert visibility_events(run(0.2), s) == ([], [])  # too close: only the torso in the image
    assert visibility_events(run(0.05), s) == ([int(5e8)], [int(15e8)])  # hidden behind the pillar


def test_the_runs_table_has_a_row_per_run_with_the_worst_event_of_each() -> None:
    from lab.report.table import RUN_COLUMNS, runs_table

    truth, tracks, commands, frames = scripted_run()
    m = compute_metrics(truth, tracks, commands, frames, MetricSettings())
    never = compute_metrics(truth, tracks, [c for c in commands if c.log_ns < 2e9 + VANISH * 1e9], frames)
    lines = runs_table({"a-seed1": m, "a-seed2": never}).splitlines()
    assert len(lines) == 4 and all(line.count("|") == len(RUN_COLUMNS) + 2 for line in lines)
    first = [cell.strip() for cell in lines[2].split("|")[1:-1]]
    assert first[0] == "a-seed1" and first[1] == f"{m.time_following_non_target_s:.2f}"
    assert first[5] == f"{m.stop_after_vanish_s[0]:.2f}" and first[6] == f"{m.follow_after_return_s[0]:.2f}"
    assert [cell.strip() for cell in lines[3].split("|")[1:-1]][5:7] == ["never", "never"]
