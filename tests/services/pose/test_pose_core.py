"""Pose combination (robot pose + person in the robot frame -> map), routes, the route map."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from services.pose.core import PoseCore, PoseHistory, PoseSettings, Route, RoutePoint, interpolate_pose
from services.pose.routemap import MapOutline, arrow_points, render_route_map, split_at_gaps
from services.pose.service import BusPoseSource, PoseService, run_pose
from shared.geometry import CameraMount, base_to_camera, kinect_intrinsics, project
from shared.membus import MemoryBus
from shared.schemas import Box, GroundTruth, RobotPose, TargetPose, TargetTrack

K = kinect_intrinsics()
MOUNT = CameraMount()


def pose(t: float, x: float, y: float, yaw: float) -> RobotPose:
    return RobotPose(stamp_ns=int(t * 1e9), seq=int(t * 100), x=x, y=y, yaw=yaw, source="odometry")


def track_of(t: float, in_robot: tuple[float, float], pl: int = 0, seq: int = 1) -> TargetTrack:
    """A track whose box centre and depth image the base_link point ``in_robot`` at chest height."""
    optical = base_to_camera(np.array([in_robot[0], in_robot[1], 1.3]), MOUNT)
    u, v = project(optical, K)
    return TargetTrack(stamp_ns=int(t * 1e9), seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=u - 30, y=v - 60, w=60, h=120), center=(float(u), float(v)),
                       depth_m=float(optical[2]), psr=10.0, psr_aver=10.0, pl=pl, learned=True,  # type: ignore[arg-type]
                       latency_ms=10.0)


def test_person_ahead_of_a_turned_robot_lands_where_geometry_says() -> None:
    core = PoseCore(PoseSettings(behind_surface_m=0.0))
    core.on_robot_pose(pose(1.0, 2.0, 1.0, math.pi / 2), received_s=0.0)
    target = core.on_track(track_of(1.0, (2.0, 0.5)), now_s=0.0)
    assert target is not None
    assert (target.robot_x, target.robot_y) == pytest.approx((2.0, 0.5))
    # facing +y: 2 m ahead is +y, 0.5 m to the left is -x
    assert (target.map_x, target.map_y) == pytest.approx((1.5, 3.0))
    assert target.frame_id == "map" and target.pl == 0 and target.stamp_ns == 1_000_000_000


def test_robot_pose_is_interpolated_at_the_track_stamp() -> None:
    core = PoseCore(PoseSettings(behind_surface_m=0.0))
    core.on_robot_pose(pose(1.0, 0.0, 0.0, 0.0), 0.0)
    core.on_robot_pose(pose(2.0, 1.0, 0.0, math.pi / 2), 0.0)
    target = core.on_track(track_of(1.5, (1.0, 0.0)), now_s=0.0)
    assert target is not None
    yaw = math.pi / 4
    assert (target.map_x, target.map_y) == pytest.approx((0.5 + math.cos(yaw), math.sin(yaw)))


def test_yaw_interpolates_across_the_pi_seam() -> None:
    a, b = pose(0.0, 0, 0, math.pi - 0.1), pose(1.0, 0, 0, -math.pi + 0.1)
    assert abs(interpolate_pose(a, b, 500_000_000)[2]) == pytest.approx(math.pi)


def test_history_refuses_stamps_far_outside_and_falls_back_to_a_recent_pose() -> None:
    history = PoseHistory(keep_ns=int(5e9))
    history.add(pose(10.0, 1.0, 2.0, 0.0), 100.0)
    assert history.at(int(10.1e9), int(0.2e9)) is not None
    assert history.at(int(50e9), int(0.2e9)) is None
    core = PoseCore(PoseSettings(behind_surface_m=0.0))
    core.on_robot_pose(pose(10.0, 1.0, 2.0, 0.0), received_s=100.0)
    # a track stamped on another clock (wall time vs sim time): the fresh newest pose is used
    assert core.on_track(track_of(1.7e9, (2.0, 0.0)), now_s=100.2) is not None
    assert core.fallbacks == 1
    assert core.on_track(track_of(1.7e9, (2.0, 0.0)), now_s=101.0) is None  # newest pose too old
    assert core.unmatched == 1


def test_no_depth_or_no_pose_gives_no_target_pose() -> None:
    core = PoseCore(PoseSettings(behind_surface_m=0.0))
    assert core.on_track(track_of(1.0, (2.0, 0.0)), now_s=0.0) is None
    core.on_robot_pose(pose(1.0, 0.0, 0.0, 0.0), 0.0)
    bad = track_of(1.0, (2.0, 0.0)).model_copy(update={"depth_m": -1.0})
    assert core.on_track(bad, now_s=0.0) is None


def test_non_finite_robot_pose_is_refused() -> None:
    core = PoseCore(PoseSettings())
    problem = core.on_robot_pose(pose(1.0, float("nan"), 0.0, 0.0), 0.0)
    assert problem is not None and problem.kind == "pose-not-finite"
    assert core.history.poses == []


def test_routes_keep_credible_person_points_and_decimate() -> None:
    core = PoseCore(PoseSettings(behind_surface_m=0.0, route_min_step_m=0.02))
    for i in range(50):
        t = 1.0 + i * 0.1
        core.on_robot_pose(pose(t, 0.05 * i, 0.0, 0.0), 0.0)
        core.on_track(track_of(t, (1.5, 0.0), pl=0 if i < 30 else 1, seq=i + 1), 0.0)
    assert len(core.robot_route.points) == 50
    assert len(core.person_route.points) == 30
    assert core.person_route.points[-1].x == pytest.approx(0.05 * 29 + 1.5)
    route = Route(min_step_m=0.1, max_points=20)
    for i in range(100):
        route.add(RoutePoint(i, i * 0.05, 0.0))
    assert len(route.points) <= 21 and route.points[-1].x == pytest.approx(4.9, abs=0.06)


def test_person_route_skips_one_frame_depth_jumps() -> None:
    route = Route(min_step_m=0.02, max_points=100, max_speed_mps=3.0)
    for i in range(10):
        x = 9.0 if i == 5 else 1.0 + 0.03 * i  # frame 5: the depth jumped to the wall behind
        route.add(RoutePoint(int(i * 33e6), x, 0.0))
    assert route.outliers == 1 and max(p.x for p in route.points) < 1.3
    route.add(RoutePoint(int(3e9), 9.0, 0.0))  # after a long gap a far point is a new start, kept
    assert route.points[-1].x == 9.0


def test_route_map_png_is_written(tmp_path: Path) -> None:
    robot = [RoutePoint(int(i * 1e8), 0.1 * i, 0.02 * i, 0.2) for i in range(60)]
    person = [RoutePoint(int(i * 1e8), 0.1 * i + 1.2, 0.02 * i + 0.2) for i in range(60) if not 20 <= i < 35]
    outline = MapOutline(walls=(((-1, -1), (8, -1)), ((8, -1), (8, 3))),
                         obstacles=(((3, 2), (4, 2), (4, 2.5)),), name="t")
    out = render_route_map(robot, person, tmp_path / "r" / "route_map.png", outline)
    image = __import__("matplotlib.image", fromlist=["imread"]).imread(out)
    assert image.shape[0] > 300 and image.shape[1] > 300
    red = (image[..., 0] > 0.8) & (image[..., 1] < 0.2) & (image[..., 2] < 0.2)
    blue = (image[..., 2] > 0.8) & (image[..., 0] < 0.2) & (image[..., 1] < 0.2)
    assert red.sum() > 200 and blue.sum() > 200
    assert len(split_at_gaps(person, 0.5)) == 2  # the absence is not bridged
    assert 8 <= len(arrow_points(robot, 0.5)) <= 14


def test_pose_service_over_the_memory_bus(tmp_path: Path) -> None:
    bus = MemoryBus()
    got: list[TargetPose] = []
    stopping = threading.Event()
    service = PoseService(PoseCore(PoseSettings(behind_surface_m=0.0)))
    worker = threading.Thread(target=run_pose, args=(service, BusPoseSource(bus, "truth"), bus, stopping),
                              kwargs={"route_map": tmp_path / "route.png", "route_map_every_s": 0.2})
    with bus.subscribe(bus.keys.target_pose, got.append):
        worker.start()
        time.sleep(0.1)
        truth = bus.publisher(bus.keys.ground_truth)
        tracks = bus.publisher(bus.keys.tracks)
        for i in range(10):
            t = 1.0 + 0.1 * i
            robot = pose(0.0, 0.1 * i, 0.0, 0.0).model_copy(update={"source": "truth"})
            truth.put(GroundTruth(stamp_ns=int(t * 1e9), seq=i, frame_seq=i, target_box=None,
                                  visible_fraction=1.0, robot=robot))
            tracks.put(track_of(t, (2.0, 0.0), seq=i + 1))
        bus.put_raw(bus.keys.tracks.key, b"junk")
        deadline = time.monotonic() + 10.0
        while len(got) < 10 and time.monotonic() < deadline:
            time.sleep(0.02)
        stopping.set()
        worker.join(10.0)
    assert not worker.is_alive()
    assert len(got) == 10 and bus.rejected == 1
    assert got[-1].map_x == pytest.approx(0.9 + 2.0) and got[-1].map_y == pytest.approx(0.0, abs=1e-9)
    assert (tmp_path / "route.png").stat().st_size > 10_000
    assert len(service.core.robot_route.points) == 10


def test_odometry_and_slam_sources_read_their_keys() -> None:
    bus = MemoryBus()
    for name, topic in (("odometry", bus.keys.odometry), ("slam", bus.keys.slam_pose)):
        seen: list[RobotPose] = []
        with BusPoseSource(bus, name).open(seen.append):  # type: ignore[arg-type]
            bus.publisher(topic).put(pose(1.0, 1.0, 2.0, 0.0))
        assert len(seen) == 1


def test_outline_from_the_simulator_map_format(tmp_path: Path) -> None:
    pytest.importorskip("services.sim.world", reason="simulator not present")
    from services.pose.mapfile import load_outline

    path = tmp_path / "m.yaml"
    path.write_text("name: test\nwalls:\n  - {start: [0, 0], end: [4, 0]}\n"
                    "  - {start: [0, 0], end: [0, 3], base_m: 2.0}\n"
                    "pillars:\n  - {at: [1, 1], radius_m: 0.2}\nboxes:\n  - {at: [3, 2], size_m: [1, 0.5, 0.7]}\n")
    outline = load_outline(path)
    assert outline.walls == (((0.0, 0.0), (4.0, 0.0)),) and len(outline.obstacles) == 2 and outline.name == "test"
