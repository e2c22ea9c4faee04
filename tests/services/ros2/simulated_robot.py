"""A simulated ROS 2 robot: the simulator's world, spoken through the stand-in node.

Each step renders one RGB-D frame of the scenario and publishes what a ROS 2 robot with a
RealSense-like camera publishes: ``CameraInfo``, the aligned depth ``Image`` (16UC1), the colour
``Image`` (rgb8), ``nav_msgs/Odometry`` and the SLAM pose (``PoseWithCovarianceStamped`` on
``pose``, as slam_toolbox publishes it), all stamped with the wall clock as a real driver
does. Every ``Twist`` the stand-in receives on ``cmd_vel`` drives the simulated base (closed
loop), so the robot only moves if the bridge delivers commands that follow the person.

Lockstep (the default): after each frame the robot waits, up to ``lockstep_s``, for the person's
``PoseStamped`` of that frame (the pipeline's answer) before the world moves on, so a loaded
machine slows the world down instead of letting the person outrun a starved tracker.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from services.sim.scenarios import get_scenario
from services.sim.simulation import SimSettings, Simulation
from tests.services.ros2 import standin
from tests.services.ros2.standin import StandIn

IMAGE = "sensor_msgs/msg/Image"
INFO = "sensor_msgs/msg/CameraInfo"
ODOM = "nav_msgs/msg/Odometry"
TWIST = "geometry_msgs/msg/Twist"
POSE = "geometry_msgs/msg/PoseStamped"
SLAM = "geometry_msgs/msg/PoseWithCovarianceStamped"


@dataclass
class Step:
    wall_s: float        # host monotonic time the frame was published
    stamp_ns: int        # its ROS header stamp
    robot_x: float
    robot_y: float
    target_distance_m: float | None
    target_visible: bool


@dataclass
class Run:
    steps: list[Step] = field(default_factory=list)
    commands: list[tuple[float, float, float]] = field(default_factory=list)  # (monotonic, linear, angular)


class SimulatedRobot:
    def __init__(self, node: StandIn, scenario: str = "turn_and_fast", fps: float = 15.0, seed: int = 1,
                 lockstep_s: float = 0.25) -> None:
        self.node = node
        self.fps = fps
        self.lockstep_s = lockstep_s
        self.sim = Simulation(get_scenario(scenario), seed, SimSettings(fps=fps), closed_loop=True)
        self.run = Run()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        node.subscribe("cmd_vel", TWIST)
        node.subscribe("dynamic_pose", POSE)
        self._seen_commands = 0

    def _apply_commands(self) -> None:
        """Feed the Twists received since the last step to the base (in the stepping thread)."""
        received = self.node.messages("cmd_vel")
        for arrived, twist in received[self._seen_commands:]:
            self.sim.command(float(twist.linear.x), float(twist.angular.z))
            self.run.commands.append((arrived, float(twist.linear.x), float(twist.angular.z)))
        self._seen_commands = len(received)

    def _publish(self, step) -> None:  # noqa: ANN001 - services.sim.simulation.SimStep
        node, now = self.node, time.time_ns()
        k = step.frame.intrinsics
        info = standin.camera_info(now, k.fx, k.fy, k.cx, k.cy, k.width, k.height)
        node.publish("camera/color/camera_info", INFO, info)
        node.publish("camera/aligned_depth_to_color/image_raw", IMAGE, standin.image(now, "16UC1", step.frame.depth))
        node.publish("camera/color/image_raw", IMAGE, standin.image(now, "rgb8", step.frame.rgb))
        node.publish("odom", ODOM, standin.odometry(now, step.odometry.x, step.odometry.y, step.odometry.yaw))
        node.publish("pose", SLAM, standin.slam_pose(now, step.slam.x, step.slam.y, step.slam.yaw))
        robot = step.truth.robot
        with self._lock:
            self.run.steps.append(Step(time.monotonic(), now, robot.x, robot.y, step.truth.target_distance_m,
                                       step.truth.target_box is not None))

    def _answered(self, stamp_ns: int) -> bool:
        poses = self.node.messages("dynamic_pose")
        return bool(poses) and poses[-1][1].header.stamp.sec * 1_000_000_000 + poses[-1][1].header.stamp.nanosec \
            >= stamp_ns

    def _loop(self, frames: int) -> None:
        period = 1.0 / self.fps
        while not self._stop.is_set() and self.sim.index + 1 < min(frames, self.sim.frame_count):
            began = time.monotonic()
            self._apply_commands()
            self._publish(self.sim.step())
            stamp = self.run.steps[-1].stamp_ns
            deadline = began + max(period, self.lockstep_s)
            while self.lockstep_s and not self._answered(stamp) and time.monotonic() < deadline:
                self._stop.wait(0.002)
            self._stop.wait(max(0.0, began + period - time.monotonic()))

    @property
    def frames_done(self) -> int:
        with self._lock:
            return len(self.run.steps)

    def start(self, frames: int) -> None:
        self._thread = threading.Thread(target=self._loop, args=(frames,), daemon=True)
        self._thread.start()

    def join(self, timeout: float) -> None:
        assert self._thread is not None
        self._thread.join(timeout)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
