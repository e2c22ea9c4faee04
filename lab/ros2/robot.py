"""The robot's end of ``lab.ros2.bench``: ROS 2 nodes as Zenoh sessions (zenoh-python + rosbags).

``peer`` is how rmw_zenoh opens a node's session (its default ``DEFAULT_RMW_ZENOH_SESSION_CONFIG``):
a peer that connects to the router, listens on a loopback port and, told by the router's gossip
where the other peers listen, links to them directly, so data between two nodes on one host does
not pass through ``rmw_zenohd``. ``client`` routes everything through the router.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
import zenoh

from services.ros2 import cdr, mapping, names
from services.ros2.settings import Ros2Settings
from shared.schemas import CameraIntrinsics

Mode = Literal["peer", "client"]
now_ns = time.monotonic_ns
"""The bench's one clock: CLOCK_MONOTONIC, system-wide, so every process's stamps compare."""
VGA = CameraIntrinsics(fx=575.0, fy=575.0, cx=319.5, cy=239.5, width=640, height=480)


def node_config(endpoint: str, mode: Mode) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"] if mode == "peer" else []))
    return config


class RosNode:
    """One ROS 2 node's session: publishes with the wire's keys and attachment, subscribes as
    rmw_zenoh does (``*`` in the hash segment)."""

    def __init__(self, endpoint: str, settings: Ros2Settings, mode: Mode, name: str) -> None:
        self.session = zenoh.open(node_config(endpoint, mode))
        self.settings = settings
        self.gid = names.gid_of(name)
        self.seq = 0
        self._declared: list[zenoh.Publisher | zenoh.Subscriber] = []

    def key(self, topic: str, msgtype: str, subscribe: bool = False) -> str:
        fq = names.fully_qualified(topic, self.settings.namespace)
        if self.settings.wire == "bridge":
            return names.bridge_key(fq)
        if subscribe:
            return names.rmw_subscription_key(self.settings.domain_id, fq, msgtype)
        return names.rmw_data_key(self.settings.domain_id, fq, msgtype, cdr.hash_segment(msgtype, "jazzy"))

    def publisher(self, topic: str, msgtype: str) -> zenoh.Publisher:
        publisher = self.session.declare_publisher(  # reliable, as a RELIABLE ROS publisher
            self.key(topic, msgtype), express=True, congestion_control=zenoh.CongestionControl.BLOCK)
        self._declared.append(publisher)
        return publisher

    def subscribe(self, topic: str, msgtype: str, callback: Callable[[zenoh.Sample], None]) -> Callable[[], None]:
        """Declare a subscriber; returns what undeclares it."""
        subscriber = self.session.declare_subscriber(self.key(topic, msgtype, subscribe=True), callback)
        self._declared.append(subscriber)

        def undeclare() -> None:
            self._declared.remove(subscriber)
            subscriber.undeclare()
        return undeclare

    def put(self, publisher: zenoh.Publisher, payload: bytes) -> None:
        attachment = None
        if self.settings.wire == "rmw_zenoh":
            self.seq += 1
            attachment = names.Attachment(self.seq, time.time_ns(), self.gid).encode()
        publisher.put(payload, attachment=attachment)

    def close(self) -> None:
        for entity in reversed(self._declared):
            entity.undeclare()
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


def camera_messages(seq: int, stamp_ns: int) -> tuple[bytes, bytes, bytes]:
    """CameraInfo, 16UC1 depth and rgb8 colour of one frame, CDR serialised (as a driver does)."""
    rgb, depth = pixels(seq)
    return (cdr.serialize(camera_info(stamp_ns), cdr.CAMERA_INFO),
            cdr.serialize(image(stamp_ns, "16UC1", depth), cdr.IMAGE),
            cdr.serialize(image(stamp_ns, "rgb8", rgb), cdr.IMAGE))


def restamped(payload: bytes, stamp_ns: int) -> bytes:
    """A CDR message that starts with a std_msgs/Header, with its stamp replaced."""
    out = bytearray(payload)
    struct.pack_into("<iI", out, 4, *divmod(stamp_ns, 1_000_000_000))
    return bytes(out)


class CameraStream:
    """``distinct`` frames serialised once, restamped per put, so the bench spends its CPU (and
    GIL) on sending and timing, not on making pixels while the other paths are measured."""

    def __init__(self, distinct: int = 8) -> None:
        self.frames = [camera_messages(seq, 0) for seq in range(distinct)]

    def messages(self, seq: int, stamp_ns: int) -> tuple[bytes, bytes, bytes]:
        info, depth, colour = self.frames[seq % len(self.frames)]
        return restamped(info, stamp_ns), restamped(depth, stamp_ns), restamped(colour, stamp_ns)


class CameraNode:
    """The robot's camera driver: CameraInfo, depth, then colour of each frame (``CameraStream``)."""

    def __init__(self, node: RosNode, stream: CameraStream) -> None:
        s = node.settings
        self.node, self.stream = node, stream
        self.info = node.publisher(s.camera_info_topic, cdr.CAMERA_INFO)
        self.depth = node.publisher(s.depth_topic, cdr.IMAGE)
        self.colour = node.publisher(s.colour_topic, cdr.IMAGE)

    def put(self, seq: int) -> tuple[int, int]:
        """(the colour header stamp, the monotonic ns its put started)."""
        stamp = time.time_ns()
        info, depth, colour = self.stream.messages(seq, stamp)
        self.node.put(self.info, info)
        self.node.put(self.depth, depth)
        start = now_ns()
        self.node.put(self.colour, colour)
        return stamp, start

    def stream_until(self, stop: threading.Event, rate: float) -> None:
        seq = 0
        while not stop.wait(1.0 / rate):
            self.put(seq)
            seq += 1


def one_hop(endpoint: str, settings: Ros2Settings, mode: Mode, count: int, rate: float) -> list[int]:
    """ns from put to callback of a Twist between two ROS nodes of ``mode`` (peers link directly,
    clients go through the router); the first tenth is warm-up."""
    talker = RosNode(endpoint, settings, mode, "hop-talker")
    listener = RosNode(endpoint, settings, mode, "hop-listener")
    arrived: dict[int, int] = {}
    twist = cdr.types()[cdr.TWIST]
    vector = cdr.types()["geometry_msgs/msg/Vector3"]
    try:
        def on_twist(sample: zenoh.Sample) -> None:
            at = now_ns()
            arrived.setdefault(int(cdr.deserialize(sample.payload.to_bytes(), cdr.TWIST).linear.x), at)

        listener.subscribe("hop", cdr.TWIST, on_twist)
        publisher = talker.publisher("hop", cdr.TWIST)
        deadline = time.monotonic() + 10.0
        # zenoh 1.10's stub types matching_status as bool; at run time it is a MatchingStatus
        while not publisher.matching_status.matching and time.monotonic() < deadline:  # type: ignore[attr-defined]
            time.sleep(0.01)
        time.sleep(1.0)  # gossip: the peers' direct link
        sent: dict[int, int] = {}
        for index in range(count):
            payload = cdr.serialize(twist(linear=vector(x=float(index), y=0.0, z=0.0),
                                          angular=vector(x=0.0, y=0.0, z=0.0)), cdr.TWIST)
            sent[index] = now_ns()
            talker.put(publisher, payload)
            time.sleep(1.0 / rate)
        time.sleep(0.3)
    finally:
        talker.close()
        listener.close()
    return [arrived[i] - start for i, start in sent.items() if i in arrived and i >= count // 10]


class Arrivals:
    """First arrival per key, noted on a transport thread."""

    def __init__(self) -> None:
        self.at: dict[int, int] = {}
        self._lock = threading.Lock()

    def note(self, key: int, at: int) -> None:
        with self._lock:
            self.at.setdefault(key, at)  # heartbeats repeat a command: keep its first arrival

    def latencies(self, sent: dict[int, int]) -> list[int]:
        with self._lock:
            return [self.at[key] - start for key, start in sent.items() if key in self.at]
