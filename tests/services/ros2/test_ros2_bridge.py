"""The bridge adapter on a real Zenoh session (the ROS side, with the stand-in node) and the
in-memory bus (the humanfollow side)."""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import zenoh

from services.ros2 import cdr
from services.ros2.rejects import RejectTally
from services.ros2.service import Ros2Bridge
from services.ros2.settings import Ros2Settings
from services.ros2.wire import RosWire
from shared.membus import MemoryBus
from shared.schemas import Health, RGBDFrame, RobotPose, TargetPose, VelocityCommand
from shared.settings import free_tcp_port
from tests.services.ros2 import standin

TWIST = cdr.TWIST


class Rig:
    def __init__(self, bridge: Ros2Bridge, robot: standin.StandIn, bus: MemoryBus, states: list) -> None:
        self.bridge, self.robot, self.bus, self.states = bridge, robot, bus, states

    def motion(self, linear: float, angular: float, seq: int = 1) -> None:
        self.bus.publisher(self.bus.keys.cmd_vel).put(VelocityCommand(
            stamp_ns=time.time_ns(), seq=seq, linear=linear, angular=angular, reason="following"))


def wait_until(predicate, timeout: float = 5.0) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


@contextmanager
def rig(wire: str = "rmw_zenoh", **overrides: object) -> Iterator[Rig]:
    port = free_tcp_port()
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    settings = Ros2Settings(wire=wire, **overrides)
    bus = MemoryBus()
    rejects = RejectTally()
    stopping = threading.Event()
    states: list[tuple[str, str]] = []
    robot = standin.StandIn(f"tcp/127.0.0.1:{port}", wire=wire, namespace=settings.namespace)
    try:
        with RosWire(session, settings, rejects) as ros:
            bridge = Ros2Bridge(settings, ros, bus, rejects)
            thread = threading.Thread(target=bridge.run, args=(stopping, lambda *s: states.append(s)), daemon=True)
            thread.start()
            assert wait_until(lambda: len(bus._subscribers) >= 3), "the bridge did not subscribe"
            yield Rig(bridge, robot, bus, states)
            stopping.set()
            thread.join(5.0)
            assert not thread.is_alive()
    finally:
        robot.close()
        session.close()


@pytest.mark.parametrize("wire", ["rmw_zenoh", "bridge"])
def test_motion_commands_reach_the_robot_as_twist(wire):
    with rig(wire) as r:
        got = r.robot.subscribe("cmd_vel", TWIST)
        assert r.bridge.cmd_vel.wait_for_subscribers(5.0)
        r.motion(0.4, -0.2)
        assert wait_until(lambda: got)
        twist = got[0][1]
        assert (twist.linear.x, twist.angular.z) == (0.4, -0.2)
        assert r.robot.dropped_without_attachment == 0
    # the bridge stopped: its last word is a zero
    assert wait_until(lambda: got[-1][1].linear.x == 0.0 and got[-1][1].angular.z == 0.0, 2.0)


def test_twist_stamped_in_a_namespace():
    with rig(cmd_vel_stamped=True, namespace="/robot1") as r:
        got = r.robot.subscribe("cmd_vel", cdr.TWIST_STAMPED)
        assert r.bridge.cmd_vel.key.startswith("0/robot1/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_")
        assert r.bridge.cmd_vel.wait_for_subscribers(5.0)
        before = time.time_ns()
        r.motion(0.1, 0.0)
        assert wait_until(lambda: got)
        msg = got[0][1]
        assert msg.header.frame_id == "base_link" and msg.twist.linear.x == 0.1
        assert abs(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec - before) < 10**9


def test_motion_silence_gives_zeros_then_quiet():
    with rig(silence_s=0.3) as r:
        r.robot.subscribe("cmd_vel", TWIST)
        assert r.bridge.cmd_vel.wait_for_subscribers(5.0)
        r.motion(0.5, 0.3)
        start = time.monotonic()
        time.sleep(2.0)
        commands = r.robot.messages("cmd_vel")
        moving = [t - start for t, m in commands if m.linear.x != 0.0]
        zeros = [t - start for t, m in commands if m.linear.x == 0.0 and m.angular.z == 0.0]
        assert moving and max(moving) < 0.3 + 0.05, "the last command was repeated past the silence limit"
        assert zeros and 0.3 <= min(zeros) < 0.5, "no zero soon after motion fell silent"
        assert max(zeros) < 1.45, "zeros went on after the hold: the bridge would fight a teleop"
        assert len(zeros) >= 15  # 20 Hz for 1 s
        assert ("degraded", "motion is silent: sent zeros") in r.states


def test_no_command_before_motion_speaks():
    with rig() as r:
        r.robot.subscribe("cmd_vel", TWIST)
        time.sleep(0.5)
        assert r.robot.messages("cmd_vel") == []


def test_graph_shows_the_bridge_node_and_topics():
    with rig(namespace="/robot1") as r:
        assert wait_until(lambda: len(r.robot.graph()) >= 9)
        tokens = r.robot.graph()
        zid = r.bridge.wire.identity.zid
        assert f"@ros2_lv/0/{zid}/0/0/NN/%/%robot1/humanfollow_bridge" in tokens
        published = {t.split("/")[9] for t in tokens if "/MP/" in t}
        subscribed = {t.split("/")[9] for t in tokens if "/MS/" in t}
        assert published == {"%robot1%cmd_vel", "%robot1%dynamic_pose", "%tf", "%diagnostics"}
        assert subscribed == {"%robot1%odom", "%robot1%pose", "%robot1%camera%color%image_raw",
                              "%robot1%camera%aligned_depth_to_color%image_raw", "%robot1%camera%color%camera_info"}


def test_bridge_mode_declares_no_tokens():
    with rig("bridge") as r:
        time.sleep(0.3)
        assert r.robot.graph() == []


@pytest.mark.parametrize("wire", ["rmw_zenoh", "bridge"])
def test_target_pose_and_health_out(wire):
    with rig(wire) as r:
        poses = r.robot.subscribe("dynamic_pose", cdr.POSE_STAMPED)
        tf = r.robot.subscribe("/tf", cdr.TF_MESSAGE)
        diagnostics = r.robot.subscribe("/diagnostics", cdr.DIAGNOSTIC_ARRAY)
        assert r.bridge.target_pose.wait_for_subscribers(5.0) and r.bridge.diagnostics.wait_for_subscribers(5.0)
        r.bus.publisher(r.bus.keys.target_pose).put(TargetPose(
            stamp_ns=123, seq=1, frame_seq=1, robot_x=2.0, robot_y=0.5, map_x=5.0, map_y=6.0, pl=0))
        r.bus.publisher(r.bus.keys.health("tracker")).put(Health(
            stamp_ns=5, seq=1, service="tracker", state="running", frames_in=1, frames_out=1, dropped=0, rejected=0))
        assert wait_until(lambda: poses and tf and diagnostics)
        pose = poses[0][1]
        assert (pose.header.frame_id, pose.pose.position.x, pose.pose.position.y) == ("base_link", 2.0, 0.5)
        transform = tf[0][1].transforms[0]
        assert (transform.header.frame_id, transform.child_frame_id) == ("base_link", "target")
        assert diagnostics[0][1].status[0].name == "humanfollow/tracker"


@pytest.mark.parametrize("wire", ["rmw_zenoh", "bridge"])
def test_odometry_in_and_bad_input_rejected(wire):
    with rig(wire) as r:
        poses: list[RobotPose] = []
        r.bus.subscribe(r.bus.keys.odometry, poses.append)
        assert r.robot.wait_for_subscriber("odom", cdr.ODOMETRY)
        now = time.time_ns()
        r.robot.publish("odom", cdr.ODOMETRY, standin.odometry(now, 1.0, 2.0, 0.5))
        assert wait_until(lambda: poses)
        assert (poses[0].x, poses[0].y, poses[0].source) == (1.0, 2.0, "odometry")
        assert poses[0].yaw == pytest.approx(0.5)
        bad = [
            ("garbage-cdr", lambda: r.robot.publish_raw("odom", cdr.ODOMETRY, b"\x00\x01\x00\x00garbage")),
            ("nan-pose", lambda: r.robot.publish("odom", cdr.ODOMETRY, standin.odometry(now + 10, math.nan, 0, 0))),
            ("stale-stamp", lambda: r.robot.publish("odom", cdr.ODOMETRY, standin.odometry(now - 5 * 10**9, 0, 0, 0))),
            ("non-monotonic-stamp", lambda: r.robot.publish("odom", cdr.ODOMETRY, standin.odometry(now - 1, 0, 0, 0))),
        ]
        if wire == "rmw_zenoh":
            bad.append(("bad-attachment", lambda: r.robot.publish(
                "odom", cdr.ODOMETRY, standin.odometry(now + 20, 0, 0, 0), attachment=False)))
        for kind, send in bad:
            send()
            assert wait_until(lambda kind=kind: r.bridge.rejects.by_kind[kind] == 1), kind
        assert len(poses) == 1, "a rejected message reached the bus"
        assert r.bridge.counters.rejected == len(bad)
        assert wait_until(lambda: r.states and "garbage-cdr" in r.states[-1][1])


def camera_burst(r: Rig, stamp_ns: int, *, colour=None, depth=None, encoding="rgb8", depth_encoding="16UC1",  # noqa: ANN001
                 info=True) -> None:
    colour = np.full((48, 64, 3), 90, np.uint8) if colour is None else colour
    depth = np.full((48, 64), 1500, np.uint16) if depth is None else depth
    if info:
        r.robot.publish("camera/color/camera_info", cdr.CAMERA_INFO,
                        standin.camera_info(stamp_ns, 50.0, 51.0, 31.5, 23.5, 64, 48))
    r.robot.publish("camera/aligned_depth_to_color/image_raw", cdr.IMAGE,
                    standin.image(stamp_ns, depth_encoding, depth))
    r.robot.publish("camera/color/image_raw", cdr.IMAGE, standin.image(stamp_ns, encoding, colour))


@pytest.mark.parametrize("wire", ["rmw_zenoh", "bridge"])
def test_camera_topics_make_rgbd_frames(wire):
    with rig(wire) as r:
        frames: list[RGBDFrame] = []
        r.bus.subscribe(r.bus.keys.frames, frames.append)
        assert r.robot.wait_for_subscriber("camera/color/image_raw", cdr.IMAGE)
        assert r.robot.wait_for_subscriber("camera/color/camera_info", cdr.CAMERA_INFO)
        now = time.time_ns()
        camera_burst(r, now)
        assert wait_until(lambda: frames)
        frame = frames[0]
        assert frame.stamp_ns == now and frame.rgb.shape == (48, 64, 3) and int(frame.depth[0, 0]) == 1500
        assert (frame.intrinsics.fx, frame.intrinsics.cy) == (50.0, 23.5)
        camera_burst(r, now + 10**8, encoding="yuv422", info=False)
        assert wait_until(lambda: r.bridge.rejects.by_kind["wrong-encoding"] == 1)
        camera_burst(r, now + 2 * 10**8, depth=np.zeros((24, 32), np.uint16), info=False)
        assert wait_until(lambda: r.bridge.rejects.by_kind["size-mismatch"] == 1)
        assert len(frames) == 1
