"""Obstacle safety from depth, as pure cores on scripted depth images (no processes, no bus)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.motion.controller import braking_speed
from services.motion.core import MotionCore, MotionSettings
from services.motion.obstacles import ObstacleMemory, ObstacleSettings, Pose, TargetBody, obstacle_cloud
from services.motion.safety import ObstacleLimiter, SafetySettings, free_distance
from shared.geometry import CameraMount, PlanarPoint, base_to_camera, kinect_intrinsics, project
from shared.schemas import Box, RGBDFrame, TargetTrack

K = kinect_intrinsics()
MOUNT = CameraMount()
OBST = ObstacleSettings()
SAFE = SafetySettings(enabled=True)


def _rays() -> tuple[np.ndarray, np.ndarray]:
    """Camera origin and per-pixel ray directions (optical depth 1) in base_link."""
    v, u = np.mgrid[0:K.height, 0:K.width]
    optical = np.stack(((u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)), axis=-1)
    return MOUNT.translation(), optical @ MOUNT.rotation().T


def column(x0: float, y: tuple[float, float], top: float = 1.8) -> np.ndarray:
    """Optical depth (m, inf where missed) of an upright panel facing the robot at x = x0."""
    origin, d = _rays()
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (x0 - origin[0]) / d[..., 0]
        py, pz = origin[1] + s * d[..., 1], origin[2] + s * d[..., 2]
    hit = (s > 0) & (py >= y[0]) & (py <= y[1]) & (pz >= 0) & (pz <= top)
    return np.where(hit, s, np.inf)


def floor() -> np.ndarray:
    origin, d = _rays()
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -origin[2] / d[..., 2]
    return np.where(s > 0, s, np.inf)


def depth_image(*layers: np.ndarray) -> np.ndarray:
    z = np.minimum.reduce(layers)
    return np.where(np.isfinite(z) & (z < 10), np.round(z * 1000), 0).astype(np.uint16)


def her_box(x: float, y: float) -> Box:
    corners = base_to_camera(np.array([[x, y - 0.25, 0.2], [x, y + 0.25, 1.7]]), MOUNT)
    uv = project(corners, K)
    (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
    return Box(x=float(u0), y=float(v0), w=float(u1 - u0), h=float(v1 - v0))


def test_a_man_ahead_becomes_points_where_he_stands_and_the_floor_none() -> None:
    cloud = obstacle_cloud(depth_image(column(1.2, (0.1, 0.5)), floor()), 7, K, MOUNT, OBST)
    assert cloud.stamp_ns == 7 and len(cloud.xy) > 3
    assert cloud.xy[:, 0].min() == pytest.approx(1.2, abs=0.05)
    assert cloud.xy[:, 1].min() >= 0.05 and cloud.xy[:, 1].max() <= 0.6     # and 0.15 m of thickness behind
    assert cloud.xy[:, 0].max() == pytest.approx(1.2 + 0.15, abs=0.06)
    assert len(obstacle_cloud(depth_image(floor()), 0, K, MOUNT, OBST).xy) == 0


def test_her_own_body_is_no_obstacle_but_a_man_beside_her_is() -> None:
    depth = depth_image(column(2.0, (-0.25, 0.25)), column(1.5, (0.6, 1.0)), floor())
    body = TargetBody(her_box(2.0, 0.0), depth_m=1.9, position=PlanarPoint(2.1, 0.0))
    cloud = obstacle_cloud(depth, 0, K, MOUNT, OBST, body)
    assert len(cloud.xy) > 3 and (cloud.xy[:, 1] > 0.5).all()          # only him
    assert (obstacle_cloud(depth, 0, K, MOUNT, OBST).xy[:, 1] < 0.3).any()   # without the exclusion: her too


def test_free_distance_along_straight_and_curved_paths() -> None:
    ahead = np.array([[1.0, 0.0]])
    assert free_distance(ahead, 1.0, 0.0, SAFE) == pytest.approx(1.0 - 0.25 - 0.4)
    assert free_distance(np.array([[1.0, 0.45]]), 1.0, 0.0, SAFE) == SAFE.horizon_m   # beside the path
    assert free_distance(ahead, 0.5, 1.0, SAFE) == SAFE.horizon_m                    # the arc turns away
    on_arc = np.array([[0.5, 0.5]])                    # a quarter circle of radius 0.5 m ends there
    assert free_distance(on_arc, 0.5, 1.0, SAFE) == pytest.approx(0.5 * math.pi / 2 - 0.25 - 0.4, abs=1e-6)
    assert free_distance(ahead, -0.2, 0.0, SAFE) == SAFE.horizon_m                   # reversing


def test_driving_at_a_wall_at_full_speed_stops_at_least_the_stop_distance_short() -> None:
    """A base that brakes at 1 m/s^2 and answers a command one step late."""
    limiter, dt = ObstacleLimiter(SAFE), 1.0 / 30.0
    wall_x, x, speed, pending = 4.0, 0.0, 0.0, 0.0
    for _ in range(300):
        points = np.array([[wall_x - x, y] for y in np.linspace(-1, 1, 41)])
        out = limiter.limit(1.2, 0.0, points, PlanarPoint(10.0 - x, 3.0))
        speed += max(-1.0 * dt, min(1.0 * dt, pending - speed))
        pending = out.linear
        x += speed * dt
    assert speed == pytest.approx(0.0, abs=1e-6)
    assert wall_x - x - SAFE.robot_radius_m >= SAFE.stop_distance_m - 0.02
    assert wall_x - x - SAFE.robot_radius_m <= SAFE.stop_distance_m + 0.15


def test_a_man_between_robot_and_target_makes_it_turn_in_place_then_drive_round_him() -> None:
    limiter = ObstacleLimiter(SAFE)
    man = np.array([[1.5, y] for y in np.linspace(-0.2, 0.2, 9)])
    her = PlanarPoint(3.0, 0.0)
    out = limiter.limit(1.0, 0.0, man, her)
    assert out.action == "detour" and out.linear == 0.0 and out.angular != 0.0
    heading = limiter.detour_heading(man, her.bearing, 1.0)
    assert heading is not None and 0.0 < abs(heading) <= SAFE.max_detour_rad
    # turned towards the detour heading, it drives along it
    c, s = math.cos(heading), math.sin(heading)
    turned = np.column_stack((c * man[:, 0] + s * man[:, 1], -s * man[:, 0] + c * man[:, 1]))
    her_now = PlanarPoint(3.0 * math.cos(-heading), 3.0 * math.sin(-heading))
    out = limiter.limit(1.0, 0.0, turned, her_now)
    assert out.linear > 0.0 and out.action in ("detour", "clear")
    # close to her, a blocked path is no reason to wander off: it just stops
    out = limiter.limit(1.0, 0.0, man - [0.9, 0.0], PlanarPoint(1.4, 0.0))
    assert out.linear == 0.0 and out.angular == 0.0 and out.action == "blocked"


def test_with_her_at_the_side_of_the_image_a_blocked_path_only_slows_and_keeps_the_turn_towards_her() -> None:
    """distractor: a detour heading 0.45 rad off her bearing turned the camera away from her as she
    walked out of the side of the image at the door frame; there the command is only capped."""
    limiter = ObstacleLimiter(SAFE)
    her = PlanarPoint(3.0 * math.cos(0.4), 3.0 * math.sin(0.4))          # 0.4 rad left: near the image edge
    frame = np.array([[1.0, y] for y in np.linspace(-0.2, 0.6, 17)])      # across both paths
    out = limiter.limit(1.0, 0.3, frame, her)
    assert out.action == "slowed" and out.angular == 0.3 and out.linear < 1.0
    centred = limiter.limit(1.0, 0.0, frame @ np.array([[math.cos(0.4), -math.sin(0.4)],
                                                        [math.sin(0.4), math.cos(0.4)]]), PlanarPoint(3.0, 0.0))
    assert centred.action == "detour"                                    # the same, straight ahead: round it


def test_a_wall_of_obstacles_leaves_no_detour_and_the_base_stands() -> None:
    wall = np.array([[0.9, y] for y in np.linspace(-2, 2, 81)])
    out = ObstacleLimiter(SAFE).limit(1.0, 0.3, wall, PlanarPoint(3.0, 0.0))
    assert 0.0 < out.linear < 0.7 and out.angular == 0.3 and out.action == "slowed"   # braking for it
    out = ObstacleLimiter(SAFE).limit(1.0, 0.3, wall - [0.3, 0.0], PlanarPoint(3.0, 0.0))
    assert out.linear == 0.0 and out.action == "blocked"


def test_memory_keeps_what_left_the_view_and_forgets_what_left_the_image() -> None:
    memory = ObstacleMemory(OBST, K, MOUNT)
    cloud = obstacle_cloud(depth_image(column(1.0, (0.3, 0.6))), 0, K, MOUNT, OBST)
    empty = obstacle_cloud(depth_image(floor()), 1, K, MOUNT, OBST)
    for i in range(10):                                 # he stands there 0.9 s
        memory.add(cloud, Pose(), 0.1 * i - 0.3)
    assert len(memory.points(Pose(), 0.6)) == len(cloud.xy)
    turned = Pose(yaw=-1.2)                             # he is now far to the left, out of view
    memory.add(empty, turned, 0.7)
    remembered = memory.points(turned, 0.7)
    assert len(remembered) == len(cloud.xy) and (remembered[:, 1] > 0.5).all()
    assert len(memory.points(turned, 0.6 + OBST.memory_s + 0.01)) == 0      # too old
    for i in range(7):
        memory.add(obstacle_cloud(depth_image(column(1.0, (-0.1, 0.2))), 2, K, MOUNT, OBST), Pose(), 1.0 + 0.1 * i)
    memory.add(empty, Pose(), 1.7)
    assert len(memory.points(Pose(), 0.6 + OBST.memory_s + 0.05)) == 0   # in view and gone from the image: gone


def test_what_came_nearer_than_the_camera_measures_is_remembered_in_view() -> None:
    memory = ObstacleMemory(OBST, K, MOUNT)
    cloud = obstacle_cloud(depth_image(column(1.0, (-0.1, 0.1))), 0, K, MOUNT, OBST)
    for i in range(10):
        memory.add(cloud, Pose(), 0.1 * i)
    memory.add(obstacle_cloud(depth_image(floor()), 1, K, MOUNT, OBST), Pose(x=0.55), 1.0)   # 0.45 m from him
    near = memory.points(Pose(x=0.55), 1.0)
    assert len(near) and near[:, 0].min() < 0.5


def test_a_person_who_walked_past_leaves_no_trail_in_memory() -> None:
    memory = ObstacleMemory(OBST, K, MOUNT)
    for i in range(40):                                 # crossing 1 m ahead at 1.2 m/s, right to left
        y = -1.6 + 1.2 * i / 30.0
        memory.add(obstacle_cloud(depth_image(column(1.0, (y - 0.2, y + 0.2))), i, K, MOUNT, OBST), Pose(), i / 30)
    memory.add(obstacle_cloud(depth_image(floor()), 99, K, MOUNT, OBST), Pose(yaw=-1.0), 1.4)
    assert len(memory.points(Pose(yaw=-1.0), 1.4)) == 0


def _track(box: Box, depth: float, seq: int) -> TargetTrack:
    return TargetTrack(stamp_ns=seq * 33_000_000, seq=seq, frame_seq=seq, track_id=1, box=box, center=box.center,
                       depth_m=depth, psr=20.0, psr_aver=20.0, pl=0, learned=True, latency_ms=5.0)


def _frame(depth: np.ndarray, t: float, seq: int) -> RGBDFrame:
    return RGBDFrame(stamp_ns=round(t * 1e9), seq=seq, intrinsics=K, rgb=np.zeros((K.height, K.width, 3), np.uint8),
                     depth=depth)


def test_the_motion_core_stops_short_of_a_man_in_front_of_her_and_ignores_her() -> None:
    her_only = depth_image(column(2.6, (-0.25, 0.25)), floor())
    slowed = depth_image(column(2.6, (-0.25, 0.25)), column(0.9, (-0.3, 0.3)), floor())
    blocked = depth_image(column(2.6, (-0.25, 0.25)), column(0.6, (-0.3, 0.3)), floor())
    box = her_box(2.6, 0.0)
    speeds = {}
    for name, depth in (("her only", her_only), ("man at 0.9 m", slowed), ("man at 0.6 m", blocked)):
        core = MotionCore(MotionSettings(safety=SAFE))
        for i in range(40):
            t = i / 30.0
            core.on_frame(_frame(depth, t, i))
            core.on_track(_track(box, 2.5, i), t)
            out = core.command(t)
        speeds[name] = (out.linear, out.reason)
    assert speeds["her only"][0] > 0.3                         # her body does not stop the robot
    # 0.25 m free before the stop distance: no faster than it can brake in that
    assert 0.0 < speeds["man at 0.9 m"][0] <= braking_speed(0.25, 1.0, 0.15) and speeds["man at 0.9 m"][1] == "limit"
    assert speeds["man at 0.6 m"] == (0.0, "limit")


def test_the_core_times_its_obstacle_memory_by_the_frames_capture_stamps() -> None:
    """Fed as fast as the host runs (as lockstep's sim time is, on a slow machine or a fast one), a
    man who stood 1 s by the stamps nearer than the camera measures is remembered after the image
    loses him, and forgotten ``memory_s`` of stamps later. Timed by host time, he was never
    "static" here (the loop takes milliseconds), and on a slow machine a walker was."""
    her_only = depth_image(column(2.6, (-0.25, 0.25)), floor())
    with_him = depth_image(column(2.6, (-0.25, 0.25)), column(0.65, (-0.3, 0.3)), floor())
    box = her_box(2.6, 0.0)
    core = MotionCore(MotionSettings(safety=SAFE))
    speeds = []
    for i in range(int(30 * (2.0 + OBST.memory_s + 0.5))):
        t = i / 30.0
        core.on_frame(_frame(with_him if t < 1.0 else her_only, t, i))
        core.on_track(_track(box, 2.5, i), t)
        speeds.append((t, core.command(t).linear))
    assert max(v for t, v in speeds if t < 2.0) == 0.0                   # he stood there, then out of the image
    assert max(v for t, v in speeds if t > 1.0 + OBST.memory_s + 0.1) > 0.3  # forgotten: it follows her


def test_where_she_stands_is_no_obstacle_in_memory_either() -> None:
    """short_disappearance: she stood 0.9 s before the first track (nothing excluded yet) and was
    remembered as static; once the robot had driven to within the camera's near range of the spot
    the memory held it there. A track of her at that spot erases what was remembered there."""
    cloud = obstacle_cloud(depth_image(column(1.8, (-0.25, 0.25))), 0, K, MOUNT, OBST)
    empty = obstacle_cloud(depth_image(floor()), 1, K, MOUNT, OBST)
    for her in (None, PlanarPoint(1.9, 0.0)):
        memory = ObstacleMemory(OBST, K, MOUNT)
        for i in range(30):                             # 1 s before the first track
            memory.add(cloud, Pose(), i / 30)
        memory.add(empty, Pose(), 1.0, her)             # the first track: her at that spot
        ghost = memory.points(Pose(x=1.2), 1.1)         # the robot drove 1.2 m on, she walked away
        assert (len(ghost) > 0) == (her is None), her
