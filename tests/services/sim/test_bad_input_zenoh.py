"""The bad-input suite on the real process graph: every key attacked while the robot follows.

``deploy.launcher up sim`` runs the router, tracker, re-id, motion, pose and monitor as processes;
the simulator (real time, ``face_to_face``) is the camera and the base. Once the robot follows,
an in-test Zenoh client sends, for a few seconds, on *every* key of ``shared.keys``: garbage, truncations and
NaN/inf payloads, and schema-valid implausible values -- 64x48 frames, 0.001 px / 1e308 px /
off-image boxes (``reid/init``, ``reid/reacquired``, the ``tracker/init`` and ``reid/enrol``
queryables), tracks 1e6 px off the image or 1e308 m deep, NaN and 1e308 poses, commands of 1e9 and
1e308 m/s and a second command sequence interleaved with motion's. Then: no service died or was
restarted, the base received no out-of-limit command and none of the intruder's (the simulator's
Health counts each refusal), every service's Health names what it refused, and the robot follows
the person again.
"""

from __future__ import annotations

import math
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from shared.bus import BusError, ZenohBus
from shared.schemas import (
    Box,
    CameraIntrinsics,
    EnrolRequest,
    FaceGallery,
    GroundTruth,
    Health,
    Reacquired,
    RGBDFrame,
    RobotPose,
    TargetInit,
    TargetPose,
    TargetTrack,
    VelocityCommand,
)
from shared.settings import BusSettings
from tests.closed_loop.analysis import follows
from tests.closed_loop.graph import SERVICES, running_graph
from tests.services.bad_input import garbage, truncations

pytestmark = pytest.mark.integration

ATTACK_S = 3.0
INTRUDER_SPEED = 1.1
TINY = Box(x=100.0, y=100.0, w=0.001, h=0.001)
HUGE = Box(x=1e308, y=0.0, w=1e308, h=1e308)
OFF = Box(x=1e6, y=1e6, w=50.0, h=100.0)


def samples(now_ns: int, seq: int) -> dict[str, list]:
    """Schema-valid implausible messages, by key name of ``shared.keys.Keys``."""
    tiny_cam = CameraIntrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width=64, height=48)
    track = TargetTrack(stamp_ns=now_ns, seq=seq, frame_seq=seq, track_id=0, box=Box(x=300, y=100, w=60, h=160),
                        center=(330.0, 180.0), depth_m=2.0, psr=9.0, psr_aver=9.0, pl=0, learned=True,
                        latency_ms=5.0)
    pose = RobotPose(stamp_ns=now_ns, seq=seq, x=0.0, y=0.0, yaw=0.0, source="odometry")
    return {
        "frames": [RGBDFrame(stamp_ns=now_ns, seq=seq, intrinsics=tiny_cam, rgb=np.zeros((48, 64, 3), np.uint8))],
        "target_init": [TargetInit(stamp_ns=now_ns, seq=seq, frame_seq=seq, box=b, source="reid")
                        for b in (TINY, HUGE, OFF)],
        "reacquired": [Reacquired(stamp_ns=now_ns, seq=seq, frame_seq=seq, box=b, face_box=b, similarity=0.99,
                                  depth_m=2.0) for b in (TINY, HUGE, OFF)],
        "tracks": [track.model_copy(update={"center": (1e6, 180.0)}), track.model_copy(update={"depth_m": 1e308}),
                   track.model_copy(update={"center": (math.nan, 0.0)})],
        "odometry": [pose.model_copy(update={"x": math.nan}), pose.model_copy(update={"y": 1e308})],
        "slam_pose": [pose.model_copy(update={"yaw": math.inf, "source": "slam"})],
        "ground_truth": [GroundTruth(stamp_ns=now_ns, seq=seq, frame_seq=seq, target_box=TINY, visible_fraction=1.0,
                                     robot=pose.model_copy(update={"x": math.inf, "source": "truth"}))],
        "target_pose": [TargetPose(stamp_ns=now_ns, seq=seq, frame_seq=seq, robot_x=3500.0, robot_y=0.0,
                                   map_x=1e308, map_y=math.nan, pl=0)],
        "gallery": [FaceGallery(stamp_ns=now_ns, seq=seq, person_id="x", embeddings=np.full((1, 128), np.nan,
                                                                                            np.float32))],
    }


def _keep_logs(workdir: Path, launcher: str, sim: str) -> None:
    """The processes' output beside the run's other files, to read a failure by."""
    (workdir / "launcher.log").write_text(launcher)
    (workdir / "sim.log").write_text(sim)


def health_kinds(health: Health) -> dict[str, int]:
    return {kind: int(n) for kind, n in re.findall(r"([a-z-]+)=(\d+)", health.detail)}


def test_every_key_under_bad_input_while_following(free_port: int, tmp_path: Path) -> None:
    with running_graph(free_port, tmp_path) as (graph, watch):
        # face_to_face: she stays ~1.2 m away. The guard holds the base at zero through the attack and
        # 1 s after it (a second command source). In long_disappearance she walked on at 0.85 m/s
        # meanwhile; in 2 of 5 runs she was then past the 4.5 m depth range, and a credible track
        # without a depth gives no command (stopped-lost): the test measured where she had walked
        # to by then, not the recovery from the attack
        with graph.sim("face_to_face", "--duration-s", "30") as sim:
            if watch.wait_for_command(follows, timeout=90.0, after=0.0) is None:
                _keep_logs(tmp_path, graph.output(), sim.output())
                pytest.fail(f"the robot never followed (logs in {tmp_path}):\n{graph.output()[-3000:]}")
            intruder = ZenohBus(BusSettings(mode="client", connect=(graph.endpoint,), robot_id=graph.robot_id))
            healths: dict[str, Health] = {}
            lock = threading.Lock()

            def keep(health: Health) -> None:
                with lock:
                    healths[health.service] = health

            motion_seq = [0]

            def spy(command: VelocityCommand) -> None:
                if command.linear not in (INTRUDER_SPEED, 1e9, 1e308):
                    motion_seq[0] = max(motion_seq[0], command.seq)

            with intruder, intruder.subscribe(intruder.keys.all_health, keep), \
                    intruder.subscribe(intruder.keys.cmd_vel, spy):
                keys = intruder.keys
                topics = {name: getattr(keys, name) for name in samples(0, 0)}
                topics["cmd_vel"] = keys.cmd_vel
                publishers = {name: intruder.publisher(topic, reliable=True) for name, topic in topics.items()}
                intruder_commands = 0
                acks = []
                attack_start = time.monotonic()
                seq = 0
                while time.monotonic() - attack_start < ATTACK_S:
                    seq += 1
                    for name, messages in samples(time.time_ns(), seq).items():
                        for payload in garbage(seq)[:3] + truncations(messages[0])[:2]:
                            intruder.put_raw(topics[name].key, payload)
                        for message in messages:   # last: a latest-only reader sees it, not the garbage
                            publishers[name].put(message)
                    for _ in range(3):               # a burst of tiny frames among the camera's
                        time.sleep(0.004)
                        publishers["frames"].put(samples(time.time_ns(), seq)["frames"][0])
                    # commands: a second sequence at motion's rate, and implausible ones that continue
                    # motion's own sequence (as read off the bus)
                    publishers["cmd_vel"].put(VelocityCommand(stamp_ns=seq, seq=seq, linear=INTRUDER_SPEED,
                                                              angular=0.0, reason="following"))
                    for linear in (1e9, 1e308):
                        publishers["cmd_vel"].put(VelocityCommand(stamp_ns=seq, seq=motion_seq[0] + 1, linear=linear,
                                                                  angular=0.0, reason="following"))
                    intruder_commands += 3
                    for payload in garbage(seq)[:3]:
                        intruder.put_raw(keys.cmd_vel.key, payload)
                        intruder.put_raw(keys.health("motion").key, payload)
                    if seq % 10 == 1:
                        for service, request in ((keys.tracker_init, TargetInit(stamp_ns=1, seq=seq, frame_seq=0,
                                                                                box=TINY, source="operator")),
                                                 (keys.enrol, EnrolRequest(stamp_ns=1, seq=seq, box=HUGE))):
                            try:
                                acks.append(intruder.request(service, request, timeout=2.0))
                            except BusError as error:   # the ACL of a secure deployment may refuse it
                                acks.append(error)
                    time.sleep(0.05)
                attack_end = time.monotonic()
                resumed = watch.wait_for_command(lambda c: follows(c) and c.linear != INTRUDER_SPEED,
                                                 timeout=20.0, after=attack_end + 1.0)
                time.sleep(2.5)   # two Health periods
                with lock:
                    final = dict(healths)
            sim_output = sim.output()
            assert sim.process.poll() is None, f"the simulator died:\n{sim_output[-3000:]}"
        output = graph.output()
    _keep_logs(tmp_path, output, sim_output)

    for name in SERVICES:
        assert f"started {name} (pid" in output and output.count(f"started {name} (pid") == 1, \
            f"{name} was restarted:\n{output[-3000:]}"
    assert all(getattr(a, "ok", False) is False for a in acks) and acks
    sim_kinds = health_kinds(final["sim"])
    # every intruder command was refused: out of limits, or not motion's stream (motion's own commands
    # that collide with a forged seq are refused as a second source too)
    assert sim_kinds.get("command-over-limit", 0) >= 1, final["sim"].detail
    assert sim_kinds.get("command-over-limit", 0) + sim_kinds.get("second-source", 0) >= intruder_commands
    assert sim_kinds.get("undecodable", 0) >= 3 * seq
    tracker = health_kinds(final["tracker"])
    tracker_log = "\n".join(line for line in output.splitlines() if "[tracker]" in line)[-3000:]
    assert tracker.get("frame-too-small", 0) >= 1 and tracker.get("undecodable", 0) >= 1, \
        f"{final['tracker'].detail}\n{tracker_log}"
    assert {"box-too-small", "box-off-image"} <= set(tracker) or "box-huge" in tracker, final["tracker"].detail
    motion = health_kinds(final["motion"])
    assert {"track-off-image", "track-depth-out-of-range"} & set(motion), final["motion"].detail
    pose = health_kinds(final["pose"])
    assert {"track-off-image", "track-depth-out-of-range"} <= set(pose), final["pose"].detail
    assert {"pose-not-finite", "pose-out-of-bounds"} & set(pose), final["pose"].detail
    reid = health_kinds(final["reid"])
    assert reid.get("frame-too-small", 0) >= 1 and "box-huge" in reid, final["reid"].detail
    story = "\n".join(line for line in output.splitlines()
                      if re.search(r"\[(tracker|reid)\].*(: PL \d -> \d|init queued|found the|restarted)", line))
    assert resumed is not None, f"the robot did not follow again after the attack (logs in {tmp_path}):\n{story}"
