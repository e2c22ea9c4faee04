"""The whole pipeline on a simulated ROS 2 robot, over real Zenoh sessions, in both wire modes.

A Zenoh router stands in for the robot's ``rmw_zenohd``; ``humanfollow up ros2`` joins it (no
router of its own) with the bridge, tracker, re-id, motion and pose. The stand-in node renders
the simulator's world and publishes it as a ROS 2 robot does (camera, depth, CameraInfo,
odometry); the Twists it receives drive the simulated base, so the robot only follows the person
if the commands come through the bridge and are right. Then the bridge dies: the base must see
nothing but zeros, or nothing at all, from then on (a ROS base times out on silence).
"""

from __future__ import annotations

import math
import os
import re
import signal
import statistics
import time
from pathlib import Path

import pytest

from shared.settings import free_tcp_port
from tests.procs import ServiceProcess
from tests.services.ros2.simulated_robot import IMAGE, SimulatedRobot
from tests.services.ros2.standin import StandIn

pytestmark = pytest.mark.integration

SERVICES = ("tracker", "reid", "motion", "pose", "ros2")
START_TIMEOUT_S = 120.0
FOLLOW_FRAMES = 165
"""11 s of the scenario at 15 fps: the target walks off, sideways and turns (turn_and_fast)."""
KILL_WINDOW_S = 0.5
IN_FLIGHT_S = 0.03
"""A command already on the wire when the bridge dies may still land just after the kill."""


def start_pipeline(port: int, workdir: Path, wire: str) -> tuple[ServiceProcess, ServiceProcess]:
    router = ServiceProcess("deploy.router", "--listen", f"tcp/127.0.0.1:{port}")
    router.wait_for(r"listening|router", 30.0)
    launcher = ServiceProcess(
        "deploy.launcher", "up", "ros2", "--connect", f"tcp/127.0.0.1:{port}", "--robot-id", f"ros{port}",
        "--grace", "3", "--set", f"reid.gallery={workdir / 'gallery.npz'}", "--set", f"ros2.wire={wire}")
    for name in SERVICES:
        launcher.wait_for(rf"\[{name}\].*{name}: running", START_TIMEOUT_S)
    return router, launcher


def bridge_pid(launcher: ServiceProcess) -> int:
    return int(re.findall(r"started ros2 \(pid (\d+)\)", launcher.output())[-1])


@pytest.mark.parametrize("wire, kill", [("rmw_zenoh", signal.SIGKILL), ("bridge", signal.SIGTERM)])
def test_a_simulated_ros2_robot_follows_the_person(tmp_path, wire, kill):  # noqa: ANN001
    port = free_tcp_port()
    router, launcher = start_pipeline(port, tmp_path, wire)
    node = robot = None
    try:
        node = StandIn(f"tcp/127.0.0.1:{port}", wire=wire)
        robot = SimulatedRobot(node)
        assert node.wait_for_subscriber("camera/color/image_raw", IMAGE, 20.0), "the bridge does not subscribe"
        robot.start(frames=FOLLOW_FRAMES + 60)
        deadline = time.monotonic() + 180.0
        while robot.frames_done < FOLLOW_FRAMES and time.monotonic() < deadline:
            time.sleep(0.05)

        # --- it follows -----------------------------------------------------------------------
        steps = list(robot.run.steps)[:FOLLOW_FRAMES]
        assert len(steps) == FOLLOW_FRAMES
        commands = node.messages("cmd_vel")
        moving = [twist for _, twist in commands if twist.linear.x > 0.05]
        start, end = steps[0], steps[-1]
        travelled = math.hypot(end.robot_x - start.robot_x, end.robot_y - start.robot_y)
        far = max(s.target_distance_m for s in steps if s.target_distance_m is not None)
        print(f"\n{wire}: {len(steps)} frames, {len(commands)} commands ({len(moving)} forward), robot travelled "
              f"{travelled:.2f} m, target distance at most {far:.2f} m")
        assert node.dropped_without_attachment == 0
        assert len(moving) >= 20, "no forward commands reached the robot"
        assert any(abs(twist.angular.z) > 0.05 for _, twist in commands), "the robot never turned"
        assert travelled >= 1.5, "the base did not follow the person"
        late = [s.target_distance_m for s in steps[-75:] if s.target_distance_m is not None]
        print(f"{wire}: target distance over the last 5 s: median {statistics.median(late):.2f} m")
        assert statistics.median(late) <= 2.8, "the person got away (a base left standing sees them 4-6 m off)"
        visible = sum(s.target_visible for s in steps) / len(steps)
        print(f"{wire}: the person in view on {visible:.0%} of the frames")
        assert visible >= 0.6, "the robot lost sight of the person"  # 75-100 % seen at load 20-30

        # --- PoseStamped of the person, against the truth at the same stamp -------------------------
        by_stamp = {s.stamp_ns: s for s in steps}
        errors = []
        for _, pose in node.messages("dynamic_pose"):
            step = by_stamp.get(pose.header.stamp.sec * 1_000_000_000 + pose.header.stamp.nanosec)
            if step is not None and step.target_distance_m is not None:
                errors.append(abs(math.hypot(pose.pose.position.x, pose.pose.position.y) - step.target_distance_m))
        assert len(errors) >= 30 and all(p.header.frame_id == "base_link" for _, p in node.messages("dynamic_pose"))
        print(f"{wire}: {len(errors)} PoseStamped, distance error median {statistics.median(errors):.3f} m")
        assert statistics.median(errors) < 0.4

        # --- the bridge dies: nothing but zeros, or nothing, reaches the base ------------------------
        killed_at = time.monotonic()
        os.kill(bridge_pid(launcher), kill)
        time.sleep(KILL_WINDOW_S + 0.2)
        after = [(t - killed_at, twist) for t, twist in node.messages("cmd_vel")
                 if killed_at < t <= killed_at + KILL_WINDOW_S]
        nonzero = [(t, twist.linear.x, twist.angular.z) for t, twist in after
                   if t > IN_FLIGHT_S and (twist.linear.x != 0.0 or twist.angular.z != 0.0)]
        zeros = [t for t, twist in after if twist.linear.x == 0.0 and twist.angular.z == 0.0]
        print(f"{wire}: {signal.Signals(kill).name} -> {len(after)} commands in the next {KILL_WINDOW_S} s, "
              f"{len(nonzero)} non-zero after {IN_FLIGHT_S} s, zeros at {[round(t, 3) for t in zeros]} s")
        assert not nonzero
        if kill == signal.SIGKILL:
            assert not [t for t, _ in after if t > IN_FLIGHT_S], "a killed bridge cannot speak"
        else:
            assert zeros, "a stopped bridge sends a final zero"

        # --- the launcher restarts it and the commands come back ------------------------------------
        launcher.wait_for(r"\[ros2\].*ros2: running", 30.0, after=killed_at)
        resumed = time.monotonic()
        deadline = resumed + 10.0
        while time.monotonic() < deadline and not [t for t, _ in node.messages("cmd_vel") if t > resumed]:
            time.sleep(0.05)
        assert [t for t, _ in node.messages("cmd_vel") if t > resumed], "no command after the restart"
    finally:
        if robot is not None:
            robot.stop()
        if node is not None:
            node.close()
        launcher.terminate(timeout=20.0)
        router.terminate()
