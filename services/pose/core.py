"""Pose core: robot pose (SLAM/odometry) + tracked person -> TargetPose in the map; the routes.

No I/O. Robot poses and tracks are matched by capture stamp: the robot pose is interpolated at
the track's ``stamp_ns`` (both must come from one clock domain: the simulator's clock, or wall
clock for a real camera and a ROS base). When the stamps do not overlap (different clock
domains, or a pose source that lags), the newest pose is used if it was received within
``max_pose_age_s`` on this host, and that fallback is counted.

Implausible input is refused, not used (``shared.plausibility``): a robot pose that is not finite
or beyond ``poses.max_abs_xy_m``, a track whose centre is off the image or whose depth is outside
the sensor range, a track older than ``max_track_age_s`` by its capture stamp
(``shared.freshness``), and a person pose that would come out beyond the bounds.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from shared.freshness import CaptureClock, FreshnessSettings
from shared.geometry import (
    CameraMount,
    PlanarPoint,
    kinect_intrinsics,
    robot_to_map,
    target_in_base,
    wrap_angle,
)
from shared.plausibility import Implausible, PoseLimits, TrackLimits, check_pose, check_target_pose, check_track
from shared.schemas import CameraIntrinsics, PersonLost, RobotPose, TargetPose, TargetTrack


class PoseSettings(BaseModel):
    """Camera model, pose matching and route keeping."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    intrinsics: CameraIntrinsics = Field(default_factory=kinect_intrinsics, description="colour camera pinhole model")
    mount: CameraMount = Field(default_factory=CameraMount, description="camera-to-base extrinsics")
    max_depth_m: float = Field(default=8.0, gt=0.0, description="depths beyond this are treated as invalid, m")
    behind_surface_m: float = Field(
        default=0.1, ge=0.0, le=0.5, description="body axis behind the seen surface (half the chest depth), m")
    match_tolerance_s: float = Field(
        default=0.2, gt=0.0, description="a track may be this far outside the pose history and still use its end, s")
    max_pose_age_s: float = Field(default=0.5, gt=0.0, description="fallback: newest pose if received within this, s")
    history_s: float = Field(default=5.0, gt=0.0, description="robot poses kept for interpolation, s")
    route_min_step_m: float = Field(
        default=0.05, ge=0.0, description="route points closer than this to the previous one are skipped, m")
    max_person_speed_mps: float = Field(
        default=3.0, gt=0.0, description="person route points implying a faster jump are outliers, m/s")
    max_route_points: int = Field(default=200_000, gt=10, description="per route; the oldest half is thinned when full")
    tracks: TrackLimits = Field(default_factory=TrackLimits, description="what a track must satisfy to be used")
    poses: PoseLimits = Field(default_factory=PoseLimits, description="bounds of robot and person poses")
    max_track_age_s: float = Field(default=1.0, gt=0.0, description="older tracks (capture stamp) are refused, s")


@dataclass(frozen=True)
class RoutePoint:
    stamp_ns: int
    x: float
    y: float
    yaw: float = 0.0


class Route:
    """A time-stamped path, decimated by distance and thinned when it grows too long.

    With ``max_speed_mps`` a point that would mean moving faster than that since the previous
    point (less than ``JUMP_WINDOW_S`` ago) is an outlier (a one-frame depth jump) and skipped.
    """

    JUMP_WINDOW_S = 1.0

    def __init__(self, min_step_m: float, max_points: int, max_speed_mps: float = math.inf) -> None:
        self.min_step_m = min_step_m
        self.max_points = max_points
        self.max_speed_mps = max_speed_mps
        self.points: list[RoutePoint] = []
        self.outliers = 0

    def add(self, point: RoutePoint, min_turn_rad: float = math.inf) -> None:
        if self.points:
            last = self.points[-1]
            moved = math.hypot(point.x - last.x, point.y - last.y)
            if moved < self.min_step_m and abs(wrap_angle(point.yaw - last.yaw)) < min_turn_rad:
                return
            dt = (point.stamp_ns - last.stamp_ns) * 1e-9
            if 0.0 < dt < self.JUMP_WINDOW_S and moved > self.max_speed_mps * dt:
                self.outliers += 1
                return
        self.points.append(point)
        if len(self.points) > self.max_points:
            half = len(self.points) // 2
            self.points = self.points[:half:2] + self.points[half:]


def interpolate_pose(a: RobotPose, b: RobotPose, stamp_ns: int) -> tuple[float, float, float]:
    """(x, y, yaw) between two poses at ``stamp_ns`` (yaw along the shorter arc)."""
    span = b.stamp_ns - a.stamp_ns
    f = 0.0 if span <= 0 else min(max((stamp_ns - a.stamp_ns) / span, 0.0), 1.0)
    return (a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), wrap_angle(a.yaw + f * wrap_angle(b.yaw - a.yaw)))


class PoseHistory:
    """Recent robot poses ordered by stamp, with the host time the newest was received."""

    def __init__(self, keep_ns: int) -> None:
        self.keep_ns = keep_ns
        self.poses: list[RobotPose] = []
        self._stamps: list[int] = []
        self.newest_received_s: float | None = None

    def add(self, pose: RobotPose, received_s: float) -> None:
        if self._stamps and pose.stamp_ns < self._stamps[-1] - self.keep_ns:  # the source's clock restarted
            self.poses.clear()
            self._stamps.clear()
        i = bisect.bisect_right(self._stamps, pose.stamp_ns)
        self._stamps.insert(i, pose.stamp_ns)
        self.poses.insert(i, pose)
        cut = bisect.bisect_left(self._stamps, self._stamps[-1] - self.keep_ns)
        del self._stamps[:cut], self.poses[:cut]
        self.newest_received_s = received_s

    def at(self, stamp_ns: int, tolerance_ns: int) -> tuple[float, float, float] | None:
        """The pose at ``stamp_ns`` if the history covers it (within ``tolerance_ns`` of its ends)."""
        if not self._stamps or stamp_ns < self._stamps[0] - tolerance_ns or stamp_ns > self._stamps[-1] + tolerance_ns:
            return None
        i = bisect.bisect_left(self._stamps, stamp_ns)
        a = self.poses[max(i - 1, 0)]
        b = self.poses[min(i, len(self.poses) - 1)]
        return interpolate_pose(a, b, stamp_ns)


class PoseCore:
    """Combines the robot pose with the person's position; keeps the robot and person routes."""

    def __init__(self, settings: PoseSettings) -> None:
        self.settings = settings
        self.history = PoseHistory(int(settings.history_s * 1e9))
        self.robot_route = Route(settings.route_min_step_m, settings.max_route_points)
        self.person_route = Route(settings.route_min_step_m, settings.max_route_points, settings.max_person_speed_mps)
        self.frame_id = "map"
        self.fallbacks = 0
        self.unmatched = 0
        self._seq = 0
        self.track_clock = CaptureClock(FreshnessSettings(max_age_s=settings.max_track_age_s))

    def on_robot_pose(self, pose: RobotPose, received_s: float) -> Implausible | None:
        """Keep a robot pose; an implausible one is returned as the problem and not kept."""
        problem = check_pose(pose, self.settings.poses)
        if problem is not None:
            return problem
        self.history.add(pose, received_s)
        self.frame_id = pose.frame_id
        self.robot_route.add(RoutePoint(pose.stamp_ns, pose.x, pose.y, pose.yaw), min_turn_rad=math.radians(5.0))
        return None

    def check_track(self, track: TargetTrack) -> Implausible | None:
        s = self.settings
        return check_track(track, (s.intrinsics.width, s.intrinsics.height), s.tracks)

    def robot_pose_for(self, stamp_ns: int, now_s: float) -> tuple[float, float, float] | None:
        s = self.settings
        pose = self.history.at(stamp_ns, int(s.match_tolerance_s * 1e9))
        if pose is not None:
            return pose
        received = self.history.newest_received_s
        if received is not None and now_s - received <= s.max_pose_age_s:
            self.fallbacks += 1
            newest = self.history.poses[-1]
            return newest.x, newest.y, newest.yaw
        return None

    def on_track(self, track: TargetTrack, now_s: float) -> TargetPose | Implausible | None:
        """The TargetPose for one track, None without a valid depth or a robot pose, or why the
        track (or the person pose it gives) is implausible."""
        s = self.settings
        problem = self.check_track(track)
        if problem is not None:
            return problem
        judged = self.track_clock.judge(track.stamp_ns, now_s)
        if not judged.accepted:
            return Implausible(f"track-{judged.verdict}", f"track {track.seq} is {judged.age_s:.3f} s old by its "
                                                          f"capture stamp (limit {s.max_track_age_s:g} s)")
        u, v = track.center
        in_robot = target_in_base(u, v, track.depth_m, s.intrinsics, s.mount, s.max_depth_m, s.behind_surface_m)
        if in_robot is None:
            return None
        pose = self.robot_pose_for(track.stamp_ns, now_s)
        if pose is None:
            self.unmatched += 1
            return None
        in_map = robot_to_map(in_robot, *pose)
        target = make_target_pose(track.stamp_ns, self._seq + 1, self.frame_id, track.frame_seq, in_robot, in_map,
                                  track.pl)
        problem = check_target_pose(target, s.poses)
        if problem is not None:
            return problem
        if track.pl == 0:
            self.person_route.add(RoutePoint(track.stamp_ns, in_map.x, in_map.y))
        self._seq += 1
        return target


def make_target_pose(stamp_ns: int, seq: int, frame_id: str, frame_seq: int, in_robot: PlanarPoint,
                     in_map: PlanarPoint, pl: PersonLost) -> TargetPose:
    return TargetPose(stamp_ns=stamp_ns, seq=seq, frame_id=frame_id, frame_seq=frame_seq,
                      robot_x=in_robot.x, robot_y=in_robot.y, map_x=in_map.x, map_y=in_map.y, pl=pl)
