"""The latency the ``ros2`` bridge adds, for cmd_vel out and for a 640x480 RGB-D frame in.

    python -m lab.ros2.bench [--commands 400] [--frames 150] [--wire rmw_zenoh|bridge]

A Zenoh router (``deploy.router``, standing in for the robot's ``rmw_zenohd``) and the bridge
(``python -m services.ros2``) run as their own processes on loopback; this process plays both
motion (or the camera's consumer) and the robot, so one CLOCK_MONOTONIC times both ends.

* cmd_vel: ``Publisher.put`` of a ``VelocityCommand`` on ``motion/cmd_vel`` -> the ``Twist``
  (rmw_zenoh key and attachment) received and deserialised by the robot side.
* frame: the robot side puts CameraInfo, the 16UC1 depth ``Image``, then the rgb8 colour
  ``Image`` (CDR serialised beforehand, as a driver does) -> the ``RGBDFrame`` decoded on
  ``camera/frame``; timed from the start of the colour put (the frame cannot exist earlier).

*Added* is the difference of the medians with the path that exists without the bridge: for
cmd_vel, the same command one hop (humanfollow publisher to subscriber through the same router,
as if motion spoke to the base directly); for a frame, the colour ``Image`` reaching a plain
subscriber beside the bridge (what any ROS consumer of the camera gets). The RGBDFrame one hop on
the humanfollow bus (shared memory) is printed for comparison. The bridge's own work
per message (map + serialise a Twist; deserialise, convert and build one RGBDFrame) is timed in
this process too.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time

import numpy as np
import zenoh

from deploy.supervisor import wait_for_port
from services.ros2 import cdr, mapping, names
from services.ros2.frames import FrameAssembler
from services.ros2.settings import Ros2Settings
from shared.bus import ZenohBus
from shared.codec import decode
from shared.schemas import CameraIntrinsics, Health, RGBDFrame, VelocityCommand
from shared.settings import BusSettings, free_tcp_port

VGA = CameraIntrinsics(fx=575.0, fy=575.0, cx=319.5, cy=239.5, width=640, height=480)


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def row(name: str, values: list[float]) -> str:
    return f"| {name} | {len(values)} | {statistics.median(values):.3f} | {percentile(values, 99):.3f} |"


class RobotSide:
    """The robot's end of the wire: publishes camera topics, receives cmd_vel (rosbags + zenoh)."""

    def __init__(self, endpoint: str, settings: Ros2Settings) -> None:
        config = zenoh.Config()
        config.insert_json5("mode", '"client"')
        config.insert_json5("connect/endpoints", f'["{endpoint}"]')
        config.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(config)
        self.settings = settings
        self.gid = names.gid_of("bench-robot")
        self.seq = 0
        self.received: dict[int, float] = {}
        self._publishers: dict[str, zenoh.Publisher] = {}
        key = self._key(settings.cmd_vel_topic, cdr.TWIST, subscribe=True)
        self._sub = self.session.declare_subscriber(key, self._on_twist)

    def _key(self, topic: str, msgtype: str, subscribe: bool = False) -> str:
        fq = names.fully_qualified(topic, self.settings.namespace)
        if self.settings.wire == "bridge":
            return names.bridge_key(fq)
        if subscribe:
            return names.rmw_subscription_key(self.settings.domain_id, fq, msgtype)
        return names.rmw_data_key(self.settings.domain_id, fq, msgtype, cdr.hash_segment(msgtype, "jazzy"))

    def _on_twist(self, sample: zenoh.Sample) -> None:
        arrived = time.monotonic()
        twist = cdr.deserialize(sample.payload.to_bytes(), cdr.TWIST)
        index = int(round(twist.angular.z * 1e4))
        self.received.setdefault(index, arrived)  # heartbeats repeat a command: keep its first arrival

    def publisher(self, topic: str, msgtype: str) -> zenoh.Publisher:
        key = self._key(topic, msgtype)
        if key not in self._publishers:
            self._publishers[key] = self.session.declare_publisher(  # reliable, as a RELIABLE ROS publisher
                key, express=True, congestion_control=zenoh.CongestionControl.BLOCK)
        return self._publishers[key]

    def put(self, publisher: zenoh.Publisher, payload: bytes) -> None:
        attachment = None
        if self.settings.wire == "rmw_zenoh":
            self.seq += 1
            attachment = names.Attachment(self.seq, time.time_ns(), self.gid).encode()
        publisher.put(payload, attachment=attachment)

    def close(self) -> None:
        self._sub.undeclare()
        for publisher in self._publishers.values():
            publisher.undeclare()
        self.session.close()


def image(stamp_ns: int, encoding: str, pixels: np.ndarray) -> object:
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).reshape(height, -1).view(np.uint8)
    return cdr.types()[cdr.IMAGE](header=mapping.header(stamp_ns, "camera"), height=height, width=width,
                                  encoding=encoding, is_bigendian=0, step=data.shape[1], data=data.reshape(-1))


def camera_info(stamp_ns: int) -> object:
    t = cdr.types()
    roi = t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    k = np.array([VGA.fx, 0, VGA.cx, 0, VGA.fy, VGA.cy, 0, 0, 1], dtype=float)
    return t[cdr.CAMERA_INFO](header=mapping.header(stamp_ns, "camera"), height=480, width=640,
                              distortion_model="plumb_bob", d=np.zeros(5), k=k, r=np.eye(3).ravel(),
                              p=np.zeros(12), binning_x=0, binning_y=0, roi=roi)


def pixels(seq: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seq)
    y, x = np.mgrid[0:480, 0:640]
    rgb = np.stack([(x + seq) % 256, y % 256, (x ^ y) % 256], -1).astype(np.uint8)
    depth = (1500 + 2 * x + rng.integers(0, 10, x.shape)).astype(np.uint16)
    return rgb, depth


def command(index: int) -> VelocityCommand:
    return VelocityCommand(stamp_ns=time.time_ns(), seq=index, linear=0.2, angular=index * 1e-4, reason="following")


def bench_commands(bus: ZenohBus, direct: ZenohBus, robot: RobotSide, count: int, rate: float) -> tuple[list, list]:
    direct_times: dict[int, float] = {}
    def on_direct(command: VelocityCommand) -> None:
        direct_times.setdefault(command.seq, time.monotonic())

    sub = direct.subscribe(direct.keys.cmd_vel, on_direct)
    through, straight = [], []
    with bus.publisher(bus.keys.cmd_vel) as out, sub:
        deadline = time.monotonic() + 60.0
        while 0 not in robot.received or 0 not in direct_times:  # warm-up: the whole path works
            if time.monotonic() > deadline:
                raise SystemExit("the bridge never delivered a command")
            out.put(command(0))
            time.sleep(0.1)
        time.sleep(0.5)
        sent: dict[int, float] = {}
        for index in range(1, count + 1):
            message = command(index)
            sent[index] = time.monotonic()
            out.put(message)
            time.sleep(1.0 / rate)
        time.sleep(0.5)
    for index, start in sent.items():
        if index in robot.received:
            through.append(1e3 * (robot.received[index] - start))
        if index in direct_times:
            straight.append(1e3 * (direct_times[index] - start))
    return through, straight


def bench_frames(bus: ZenohBus, robot: RobotSide, count: int, rate: float) -> tuple[list[float], list[float]]:
    """(through the bridge, the colour Image one hop to a plain subscriber beside it)."""
    s = robot.settings
    arrivals: dict[int, float] = {}
    ros_arrivals: dict[int, float] = {}
    lock = threading.Lock()

    def on_image(sample: zenoh.Sample) -> None:
        arrived = time.monotonic()
        msg = cdr.deserialize(sample.payload.to_bytes(), cdr.IMAGE)
        with lock:
            ros_arrivals.setdefault(mapping.ns_of(msg.header.stamp), arrived)

    def on_frame(key: str, payload: bytes, kind: str | None) -> None:
        arrived = time.monotonic()
        frame = decode(payload, RGBDFrame)
        with lock:
            arrivals.setdefault(frame.stamp_ns, arrived)

    info_pub = robot.publisher(s.camera_info_topic, cdr.CAMERA_INFO)
    depth_pub = robot.publisher(s.depth_topic, cdr.IMAGE)
    colour_pub = robot.publisher(s.colour_topic, cdr.IMAGE)
    ros_consumer = robot.session.declare_subscriber(robot._key(s.colour_topic, cdr.IMAGE, subscribe=True), on_image)
    with bus.subscribe_raw(bus.keys.frames.key, on_frame):
        deadline = time.monotonic() + 10.0
        # zenoh 1.10's stub types matching_status as bool; at run time it is a MatchingStatus
        while not colour_pub.matching_status.matching and time.monotonic() < deadline:  # type: ignore[attr-defined]
            time.sleep(0.01)
        time.sleep(0.5)
        sent: dict[int, float] = {}
        for seq in range(count):
            rgb, depth = pixels(seq)
            stamp = time.time_ns()
            info = cdr.serialize(camera_info(stamp), cdr.CAMERA_INFO)
            depth_cdr = cdr.serialize(image(stamp, "16UC1", depth), cdr.IMAGE)
            colour_cdr = cdr.serialize(image(stamp, "rgb8", rgb), cdr.IMAGE)
            robot.put(info_pub, info)
            robot.put(depth_pub, depth_cdr)
            sent[stamp] = time.monotonic()
            robot.put(colour_pub, colour_cdr)
            time.sleep(1.0 / rate)
        time.sleep(0.5)
    ros_consumer.undeclare()
    with lock:
        through = [1e3 * (arrivals[stamp] - start) for stamp, start in sent.items() if stamp in arrivals]
        plain = [1e3 * (ros_arrivals[stamp] - start) for stamp, start in sent.items() if stamp in ros_arrivals]
    return through, plain


def bench_direct_frames(bus: ZenohBus, direct: ZenohBus, count: int, rate: float) -> list[float]:
    arrivals: dict[int, float] = {}

    def on_frame(key: str, payload: bytes, kind: str | None) -> None:
        arrived = time.monotonic()
        frame = decode(payload, RGBDFrame)
        arrivals.setdefault(frame.seq, arrived)

    with bus.publisher(bus.keys.frames) as out, \
            direct.subscribe_raw(bus.keys.frames.key, on_frame):
        out.wait_for_subscribers(10.0)
        time.sleep(0.5)
        sent = {}
        for seq in range(1, count + 1):
            rgb, depth = pixels(seq)
            frame = RGBDFrame(stamp_ns=time.time_ns(), seq=seq, intrinsics=VGA, rgb=rgb, depth=depth)
            sent[seq] = time.monotonic()
            out.put(frame)
            time.sleep(1.0 / rate)
        time.sleep(0.5)
    return [1e3 * (arrivals[seq] - start) for seq, start in sent.items() if seq in arrivals]


def bridge_work(count: int) -> tuple[list[float], list[float]]:
    """The bridge's CPU work per message, in this process (no transport)."""
    twist_ms, frame_ms = [], []
    for index in range(count):
        start = time.perf_counter()
        msgtype, msg = mapping.twist(command(index), stamped=False, frame_id="base_link", stamp_ns=time.time_ns())
        cdr.serialize(msg, msgtype)
        twist_ms.append(1e3 * (time.perf_counter() - start))
    assembler = FrameAssembler(pair_tolerance_s=0.02, max_age_s=10.0, frame_id="camera", with_depth=True,
                               compressed=False, clock_ns=time.time_ns)
    for seq in range(min(count, 60)):
        rgb, depth = pixels(seq)
        stamp = time.time_ns()
        info = cdr.serialize(camera_info(stamp), cdr.CAMERA_INFO)
        depth_cdr = cdr.serialize(image(stamp, "16UC1", depth), cdr.IMAGE)
        colour_cdr = cdr.serialize(image(stamp, "rgb8", rgb), cdr.IMAGE)
        start = time.perf_counter()
        assembler.on_camera_info(cdr.deserialize(info, cdr.CAMERA_INFO))
        assembler.on_depth(cdr.deserialize(depth_cdr, cdr.IMAGE))
        frame = assembler.on_colour(cdr.deserialize(colour_cdr, cdr.IMAGE))
        frame_ms.append(1e3 * (time.perf_counter() - start))
        assert frame is not None
    return twist_ms, frame_ms


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.ros2.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--commands", type=int, default=400, help="cmd_vel messages (default %(default)s)")
    parser.add_argument("--command-rate", type=float, default=50.0, help="Hz (default %(default)s)")
    parser.add_argument("--frames", type=int, default=150, help="640x480 RGB-D frames (default %(default)s)")
    parser.add_argument("--frame-rate", type=float, default=15.0, help="Hz (default %(default)s)")
    parser.add_argument("--wire", choices=("rmw_zenoh", "bridge"), default="rmw_zenoh")
    args = parser.parse_args(argv)

    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    robot_id = f"bench{port}"
    router = subprocess.Popen([sys.executable, "-m", "deploy.router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    bridge = None
    try:
        if not wait_for_port("127.0.0.1", port, 30.0):
            raise SystemExit("the router did not come up")
        bridge = subprocess.Popen([sys.executable, "-m", "services.ros2", "--mode", "client", "--connect", endpoint,
                                   "--robot-id", robot_id, "--wire", args.wire, "--log-level", "WARNING"])
        settings = Ros2Settings(wire=args.wire)
        client = BusSettings(mode="client", connect=(endpoint,), robot_id=robot_id)
        robot = RobotSide(endpoint, settings)
        with ZenohBus(client) as bus, ZenohBus(client) as direct:
            health: list[Health] = []
            watch = bus.subscribe(bus.keys.health("ros2"), health.append)
            time.sleep(4.0)  # the bridge is up and subscribed
            cmd_through, cmd_direct = bench_commands(bus, direct, robot, args.commands, args.command_rate)
            frame_through, frame_plain = bench_frames(bus, robot, args.frames, args.frame_rate)
            frame_direct = bench_direct_frames(bus, direct, args.frames, args.frame_rate)
            time.sleep(1.2)
            watch.close()
        robot.close()
    finally:
        if bridge is not None:
            bridge.terminate()
            bridge.wait(10)
        router.terminate()
        router.wait(10)
    twist_work, frame_work = bridge_work(args.commands)
    print(f"\nros2 bridge latency ({args.wire} wire, loopback, one router), ms\n")
    print("| path | n | median | p99 |\n|---|---|---|---|")
    print(row("cmd_vel: VelocityCommand put -> Twist received, through the bridge", cmd_through))
    print(row("cmd_vel: the same command one hop, no bridge", cmd_direct))
    print(row("frame: colour Image put -> RGBDFrame decoded, through the bridge", frame_through))
    print(row("frame: the colour Image one hop to a plain ROS-side subscriber (deserialised)", frame_plain))
    print(row("frame: an RGBDFrame one hop on the humanfollow bus, no bridge", frame_direct))
    print(row("bridge work: map + serialise one Twist", twist_work))
    print(row("bridge work: deserialise + convert + build one 640x480 RGBDFrame", frame_work))
    added_cmd = statistics.median(cmd_through) - statistics.median(cmd_direct)
    added_frame = statistics.median(frame_through) - statistics.median(frame_plain)
    print(f"\nadded by the bridge, median through it minus median without it: cmd_vel {added_cmd:.3f} ms "
          f"(vs motion's command one hop; goal <= 1), frame {added_frame:.3f} ms (vs the robot's Image reaching "
          f"any subscriber; goal <= 3)")
    lost = args.commands - len(cmd_through), args.frames - len(frame_through)
    print(f"not received: {lost[0]} commands, {lost[1]} frames")
    if health:
        h = health[-1]
        print(f"the bridge's last Health: in={h.frames_in} out={h.frames_out} dropped={h.dropped} "
              f"rejected={h.rejected} {h.detail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
