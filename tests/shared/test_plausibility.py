"""The plausibility checks (shared.plausibility) and the rate-limited, per-kind rejection count."""

from __future__ import annotations

import logging
import math

import pytest

from shared.membus import MemoryBus
from shared.plausibility import (
    BoxLimits,
    CommandLimits,
    PoseLimits,
    Rejections,
    TrackLimits,
    check_box,
    check_command,
    check_pose,
    check_target_pose,
    check_track,
)
from shared.runtime import Counters, ServiceRuntime
from shared.schemas import Box, RobotPose, TargetPose, TargetTrack
from shared.settings import BusSettings

IMAGE = (640, 480)
LIMITS = BoxLimits()


def box(x: float, y: float, w: float, h: float) -> Box:
    return Box(x=x, y=y, w=w, h=h)


@pytest.mark.parametrize(("candidate", "kind"), [
    (box(100, 100, 0.001, 0.001), "box-too-small"),
    (box(100, 100, 5, 200), "box-too-small"),
    (box(636, 100, 50, 100), "box-too-small"),           # only 4 px of it inside the image
    (box(1e6, 1e6, 50, 100), "box-off-image"),
    (box(-500, 100, 50, 100), "box-off-image"),
    (box(0, 0, 1e308, 1e308), "box-off-image"),          # covers the image, but it is a sliver of the box
    (box(1e308, 0, 1e308, 10), "box-huge"),              # x + w overflows
    (box(-300, 100, 400, 100), "box-off-image"),         # three quarters outside
])
def test_implausible_boxes_are_named_by_kind(candidate: Box, kind: str) -> None:
    problem = check_box(candidate, IMAGE, LIMITS)
    assert problem is not None and problem.kind == kind, problem


@pytest.mark.parametrize("candidate", [box(100, 80, 60, 160), box(600, 0, 60, 100), box(0, 0, 640, 480),
                                       box(0, 0, 8, 8)])
def test_plausible_boxes_pass(candidate: Box) -> None:
    assert check_box(candidate, IMAGE, LIMITS) is None


def track(center: tuple[float, float] = (320.0, 240.0), depth: float = 2.0, psr: float = 9.0) -> TargetTrack:
    return TargetTrack(stamp_ns=1, seq=1, frame_seq=1, track_id=0, box=box(290, 140, 60, 200), center=center,
                       depth_m=depth, psr=psr, psr_aver=8.0, pl=0, learned=True, latency_ms=5.0)


@pytest.mark.parametrize(("candidate", "kind"), [
    (track(center=(1e6, 240.0)), "track-off-image"),
    (track(center=(320.0, -40.0)), "track-off-image"),
    (track(center=(math.nan, 240.0)), "track-not-finite"),
    (track(depth=math.inf), "track-not-finite"),
    (track(psr=math.nan), "track-not-finite"),
    (track(depth=1e308), "track-depth-out-of-range"),
    (track(depth=0.01), "track-depth-out-of-range"),
    (track(depth=-5.0), "track-depth-out-of-range"),
])
def test_implausible_tracks(candidate: TargetTrack, kind: str) -> None:
    problem = check_track(candidate, IMAGE, TrackLimits())
    assert problem is not None and problem.kind == kind, problem


def test_a_track_without_depth_and_one_at_the_edge_pass() -> None:
    assert check_track(track(depth=-1.0), IMAGE, TrackLimits()) is None
    assert check_track(track(center=(640.0, 0.0), depth=11.5), IMAGE, TrackLimits()) is None


def pose(x: float = 1.0, y: float = 2.0, yaw: float = 0.5, cov: float = 0.0) -> RobotPose:
    return RobotPose(stamp_ns=1, seq=1, x=x, y=y, yaw=yaw, covariance=(cov,) * 9, source="odometry")


@pytest.mark.parametrize(("candidate", "kind"), [
    (pose(x=math.nan), "pose-not-finite"), (pose(yaw=math.inf), "pose-not-finite"),
    (pose(cov=math.nan), "pose-not-finite"), (pose(y=1e308), "pose-out-of-bounds"),
    (pose(x=-2e4), "pose-out-of-bounds"), (pose(yaw=1e9), "pose-out-of-bounds"),
])
def test_implausible_poses(candidate: RobotPose, kind: str) -> None:
    problem = check_pose(candidate, PoseLimits())
    assert problem is not None and problem.kind == kind
    assert check_pose(pose(), PoseLimits()) is None


def test_target_pose_bounds() -> None:
    far = TargetPose(stamp_ns=1, seq=1, frame_seq=1, robot_x=3500.0, robot_y=0.0, map_x=1e5, map_y=0.0, pl=0)
    problem = check_target_pose(far, PoseLimits())
    assert problem is not None and problem.kind == "pose-out-of-bounds"


@pytest.mark.parametrize(("linear", "angular", "kind"), [
    (1e9, 0.0, "command-over-limit"), (1e308, 0.0, "command-over-limit"), (0.0, -2.5, "command-over-limit"),
    (-1.3, 0.0, "command-over-limit"), (math.nan, 0.0, "command-not-finite"), (0.0, math.inf, "command-not-finite"),
])
def test_implausible_commands(linear: float, angular: float, kind: str) -> None:
    problem = check_command(linear, angular, CommandLimits())
    assert problem is not None and problem.kind == kind
    assert check_command(1.2, -2.0, CommandLimits()) is None


def test_rejections_count_every_one_and_log_once_per_kind_then_rate_limited(caplog) -> None:
    now = [0.0]
    counters = Counters()
    rejections = Rejections(counters, logging.getLogger("test.rejections"), period=10.0, clock=lambda: now[0])
    tiny = check_box(box(1, 1, 0.001, 0.001), IMAGE, LIMITS)
    off = check_box(box(1e6, 1, 50, 50), IMAGE, LIMITS)
    assert tiny is not None and off is not None
    with caplog.at_level(logging.WARNING, "test.rejections"):
        for _ in range(100):
            rejections.reject(tiny, "init")
            now[0] += 0.01
        rejections.reject(off, "init")
        now[0] = 20.0
        rejections.reject(tiny, "init")
    assert counters.rejected == 102
    assert counters.rejected_kinds == {"box-too-small": 101, "box-off-image": 1}
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 3
    assert "box-too-small" in lines[0] and "box-off-image" in lines[1]
    assert "99 more like it since" in lines[2]


def test_health_names_the_rejected_kinds_and_counts_undecodable_payloads() -> None:
    bus = MemoryBus()
    with ServiceRuntime("probe", BusSettings(), bus=bus, handle_signals=False, health_period=60.0) as rt, \
            bus.queue(bus.keys.tracks):
        rejections = Rejections(rt.counters, logging.getLogger("test.health"))
        problem = check_track(track(center=(1e6, 0.0)), IMAGE, TrackLimits())
        assert problem is not None
        rejections.reject(problem)
        rejections.reject(problem)
        bus.put_raw(bus.keys.tracks.key, b"\x00garbage")
        health = rt.health()
    assert health.rejected == 3
    assert "rejected track-off-image=2 undecodable=1" in health.detail
