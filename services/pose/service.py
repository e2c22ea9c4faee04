"""Pose bus adapter: robot pose source + TargetTrack in, TargetPose out, route map on disk.

The robot pose comes through a :class:`RobotPoseSource`. Three bus sources exist: the SLAM pose
(``keys.slam_pose``), the base odometry (``keys.odometry``) and, for evaluation only, the
simulator's ground truth (``GroundTruth.robot``). A ROS 2 bridge (``nav_msgs/Odometry`` or a
SLAM ``PoseWithCovarianceStamped``) plugs in as one more class with the same ``open`` method:
it converts each message into a ``RobotPose`` and hands it to the callback.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Literal, Protocol

from services.pose.core import PoseCore
from services.pose.routemap import MapOutline, render_route_map
from shared.bus import ZenohBus
from shared.membus import MemoryBus
from shared.plausibility import Implausible, Rejections
from shared.runtime import Counters
from shared.schemas import GroundTruth, RobotPose, TargetPose, TargetTrack

log = logging.getLogger("humanfollow.pose")

SourceName = Literal["slam", "odometry", "truth"]


class RobotPoseSource(Protocol):
    """Delivers robot poses to ``callback`` (on any thread) while the returned context is open."""

    def open(self, callback: Callable[[RobotPose], None]) -> AbstractContextManager[object]: ...


class BusPoseSource:
    """Robot poses from the bus: the SLAM pose, the odometry, or the simulator's ground truth."""

    def __init__(self, bus: ZenohBus | MemoryBus, name: SourceName) -> None:
        self.bus = bus
        self.name = name

    def open(self, callback: Callable[[RobotPose], None]) -> AbstractContextManager[object]:
        keys = self.bus.keys
        if self.name == "truth":
            def from_truth(truth: GroundTruth) -> None:
                if truth.robot is not None:
                    callback(truth.robot.model_copy(update={"stamp_ns": truth.stamp_ns}))
            return self.bus.subscribe(keys.ground_truth, from_truth)
        return self.bus.subscribe(keys.slam_pose if self.name == "slam" else keys.odometry, callback)


class PoseService:
    """Thread-safe wrapper: poses arrive on the bus thread, tracks on the service loop.

    Refused poses and tracks are counted per kind into ``counters`` (the runtime's, for Health).
    """

    def __init__(self, core: PoseCore, clock: Callable[[], float] = time.monotonic,
                 counters: Counters | None = None) -> None:
        self.core = core
        self.clock = clock
        self.lock = threading.Lock()
        self.rejections = Rejections(counters, log)

    @property
    def bad_poses(self) -> int:
        return self.rejections.count("pose-not-finite") + self.rejections.count("pose-out-of-bounds")

    def on_robot_pose(self, pose: RobotPose) -> None:
        with self.lock:
            problem = self.core.on_robot_pose(pose, self.clock())
        if problem is not None:
            self.rejections.reject(problem, what=f"robot pose from {pose.source}")

    def on_track(self, track: TargetTrack) -> TargetPose | None:
        with self.lock:
            result = self.core.on_track(track, self.clock())
        if isinstance(result, Implausible):
            self.rejections.reject(result, what=f"track {track.seq}")
            return None
        return result

    def write_route_map(self, path: Path, outline: MapOutline | None, title: str) -> Path:
        with self.lock:
            robot = list(self.core.robot_route.points)
            person = list(self.core.person_route.points)
        return render_route_map(robot, person, path, outline, title)


def run_pose(service: PoseService, source: RobotPoseSource, bus: ZenohBus | MemoryBus, stopping: threading.Event,
             route_map: Path | None = None, outline: MapOutline | None = None,
             route_map_every_s: float = 10.0, counters: Counters | None = None) -> None:
    """The service loop until ``stopping``; writes the route map periodically and at the end."""
    keys = bus.keys
    next_map = time.monotonic() + route_map_every_s
    warned_fallback = False
    with source.open(service.on_robot_pose), bus.queue(keys.tracks, maxsize=64) as tracks, \
            bus.publisher(keys.target_pose) as out:
        while not stopping.is_set():
            track = tracks.get(timeout=0.1)
            if track is not None:
                target = service.on_track(track)
                with service.lock:
                    fallbacks = service.core.fallbacks
                if target is not None:
                    out.put(target)
                if fallbacks and not warned_fallback:
                    warned_fallback = True
                    log.warning("pose: track stamps are outside the robot pose history; using the newest "
                                "pose instead (different clock domains?)")
                if counters is not None:
                    counters.frames_in += 1
                    counters.frames_out += target is not None
                    counters.dropped = tracks.dropped
            if route_map is not None and time.monotonic() >= next_map:
                next_map = time.monotonic() + route_map_every_s
                write_map_logged(service, route_map, outline)
    if route_map is not None:
        write_map_logged(service, route_map, outline)


def write_map_logged(service: PoseService, path: Path, outline: MapOutline | None) -> None:
    try:
        service.write_route_map(path, outline, "Routes of the person and the robot")
    except (OSError, ValueError) as error:
        log.error("pose: could not write the route map %s: %s", path, error)
