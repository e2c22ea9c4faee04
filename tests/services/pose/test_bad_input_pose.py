"""Bad input on every key pose reads: the robot pose (odometry, SLAM or ground truth) and tracks.

Garbage and truncations (undecodable); schema-valid robot poses that are NaN, inf or 1e308 (the
schema allows them: only plausibility stops them); tracks whose centre is 1e6 px off the image
(which once put the person 3.5 km away) or whose depth is 1e308. Pose must keep publishing
plausible person poses from the good input, publish nothing implausible, and count every refusal.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from services.pose.core import PoseCore, PoseSettings
from services.pose.service import BusPoseSource, PoseService, run_pose
from shared.geometry import CameraMount, base_to_camera, kinect_intrinsics, project
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import Box, GroundTruth, RobotPose, TargetPose, TargetTrack
from tests.services.bad_input import garbage, truncations

SETTINGS = PoseSettings(behind_surface_m=0.0)


def robot(t: float, along: float, source: str = "odometry", **update: object) -> RobotPose:
    good = RobotPose(stamp_ns=int(t * 1e9), seq=int(t * 100), x=along, y=0.0, yaw=0.0,
                     source=source)  # type: ignore[arg-type]
    return good.model_copy(update=update)


def track(t: float, seq: int, **update: object) -> TargetTrack:
    optical = base_to_camera(np.array([2.0, 0.0, 1.3]), CameraMount())
    u, v = project(optical, kinect_intrinsics())
    good = TargetTrack(stamp_ns=int(t * 1e9), seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=u - 30, y=v - 60, w=60, h=120), center=(float(u), float(v)),
                       depth_m=float(optical[2]), psr=10.0, psr_aver=10.0, pl=0, learned=True, latency_ms=10.0)
    return good.model_copy(update=update)


BAD_POSES = {"pose-not-finite": [{"x": math.nan}, {"yaw": math.inf}, {"y": -math.inf},
                                 {"covariance": (math.nan,) * 9}],
             "pose-out-of-bounds": [{"x": 1e308}, {"y": -1e7}, {"yaw": 1e308}]}
BAD_TRACKS = {"track-off-image": [{"center": (1e6, 240.0)}], "track-depth-out-of-range": [{"depth_m": 1e308}]}


@pytest.mark.parametrize("source", ["odometry", "slam", "truth"])
def test_implausible_poses_and_tracks_are_refused_and_counted(source: str) -> None:
    bus = MemoryBus()
    counters = Counters()
    service = PoseService(PoseCore(SETTINGS), counters=counters)
    stopping = threading.Event()
    worker = threading.Thread(target=run_pose, args=(service, BusPoseSource(bus, source), bus, stopping),
                              kwargs={"counters": counters})
    got: list[TargetPose] = []
    pose_source = "truth" if source == "truth" else source
    topic = {"odometry": bus.keys.odometry, "slam": bus.keys.slam_pose, "truth": bus.keys.ground_truth}[source]
    publisher = bus.publisher(topic)

    def put_pose(pose: RobotPose) -> None:
        if source == "truth":
            publisher.put(GroundTruth(stamp_ns=pose.stamp_ns, seq=pose.seq, frame_seq=pose.seq, target_box=None,
                                      visible_fraction=0.0, robot=pose))
        else:
            publisher.put(pose)

    with bus.subscribe(bus.keys.target_pose, got.append):
        worker.start()
        time.sleep(0.1)
        tracks = bus.publisher(bus.keys.tracks)
        sample = robot(1.0, 0.0, pose_source)
        bad_payloads = garbage() + truncations(sample if source != "truth" else GroundTruth(
            stamp_ns=1, seq=1, frame_seq=1, target_box=None, visible_fraction=0.0, robot=sample))
        seq = 0
        t0 = 1.0
        for i in range(20):
            t = t0 + 0.1 * i
            put_pose(robot(t, 0.1 * i, pose_source))
            for updates in BAD_POSES.values():
                for update in updates:
                    put_pose(robot(t + 0.05, 0.1 * i, pose_source, **update))
            seq += 1
            tracks.put(track(t, seq))
            for updates in BAD_TRACKS.values():
                for update in updates:
                    seq += 1
                    tracks.put(track(t, seq, **update))
            time.sleep(0.01)
        for payload in bad_payloads:
            bus.put_raw(topic.key, payload)
            bus.put_raw(bus.keys.tracks.key, payload)
        deadline = time.monotonic() + 10.0
        while (len(got) < 20 or counters.rejected_kinds["track-off-image"] < 20) and time.monotonic() < deadline:
            time.sleep(0.02)
        stopping.set()
        worker.join(10.0)
    assert not worker.is_alive()
    assert len(got) == 20
    assert all(math.isfinite(p.map_x) and abs(p.map_x) < 10 and abs(p.map_y) < 10 for p in got)
    assert dict(counters.rejected_kinds) == {"pose-not-finite": 80, "pose-out-of-bounds": 60,
                                             "track-off-image": 20, "track-depth-out-of-range": 20}
    assert service.bad_poses == 140
    assert bus.rejected == 2 * len(bad_payloads)
