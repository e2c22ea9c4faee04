"""A stand-in ROS 2 node for the tests: zenoh-python + rosbags, written from the documented rules
(../shared/docs/ros2-wire.md), not from the bridge's code.

In ``rmw_zenoh`` mode it behaves as an rmw_zenoh node does: it publishes on
``<domain>/<topic>/<dds type>/<RIHS01 hash>`` with the 33-byte attachment on every sample,
subscribes with ``*`` in the hash segment and drops every sample without a valid attachment.
In ``bridge`` mode it is what zenoh-bridge-ros2dds puts on Zenoh for a DDS node: the topic name
as the key, CDR only. ``graph()`` reads the liveliness tokens as ``ros2 topic list`` does.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from collections import defaultdict

import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)


def dds(msgtype: str) -> str:
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


class StandIn:
    def __init__(self, endpoint: str, wire: str = "rmw_zenoh", domain_id: int = 0, namespace: str = "",
                 humble: bool = False) -> None:
        self.wire = wire
        self.domain_id = domain_id
        self.namespace = namespace.strip("/")
        self.humble = humble
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps("client"))
        config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        config.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(config)
        self.gid = bytes(range(16))
        self._seq = itertools.count(1)
        self._lock = threading.Lock()
        self.received: dict[str, list[tuple[float, object]]] = defaultdict(list)
        self.dropped_without_attachment = 0
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list = []

    # --- names --------------------------------------------------------------------------------
    def _topic(self, name: str) -> str:
        return name.strip("/") if name.startswith("/") else "/".join(p for p in (self.namespace, name) if p)

    def key(self, name: str, msgtype: str, *, subscribe: bool = False) -> str:
        topic = self._topic(name)
        if self.wire == "bridge":
            return topic
        type_hash = "*" if subscribe else ("TypeHashNotSupported" if self.humble else STORE.hash_rihs01(msgtype))
        return f"{self.domain_id}/{topic}/{dds(msgtype)}/{type_hash}"

    # --- publish ------------------------------------------------------------------------------
    def publish(self, name: str, msgtype: str, msg: object, *, attachment: bool = True) -> None:
        self.publish_raw(name, msgtype, bytes(STORE.serialize_cdr(msg, msgtype)), attachment=attachment)

    def publish_raw(self, name: str, msgtype: str, payload: bytes, *, attachment: bool = True) -> None:
        key = self.key(name, msgtype)
        if key not in self._publishers:
            self._publishers[key] = self.session.declare_publisher(key)
        extra = None
        if self.wire == "rmw_zenoh" and attachment:
            extra = zenoh.ext.z_serialize((zenoh.ext.Int64(next(self._seq)), zenoh.ext.Int64(time.time_ns()), self.gid))
        self._publishers[key].put(payload, attachment=extra)

    def wait_for_subscriber(self, name: str, msgtype: str, timeout: float = 10.0) -> bool:
        key = self.key(name, msgtype)
        if key not in self._publishers:
            self._publishers[key] = self.session.declare_publisher(key)
        deadline = time.monotonic() + timeout
        while not self._publishers[key].matching_status.matching:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    # --- subscribe ----------------------------------------------------------------------------
    def subscribe(self, name: str, msgtype: str) -> list[tuple[float, object]]:
        into = self.received[name]

        def on_sample(sample: zenoh.Sample) -> None:
            arrived = time.monotonic()
            if self.wire == "rmw_zenoh" and not self._valid_attachment(sample.attachment):
                with self._lock:
                    self.dropped_without_attachment += 1
                return
            msg = STORE.deserialize_cdr(sample.payload.to_bytes(), msgtype)
            with self._lock:
                into.append((arrived, msg))

        self._subscribers.append(self.session.declare_subscriber(self.key(name, msgtype, subscribe=True), on_sample))
        return into

    @staticmethod
    def _valid_attachment(attachment: zenoh.ZBytes | None) -> bool:
        """rmw_zenoh's rule: no (or a malformed) attachment, no sample."""
        if attachment is None or len(attachment.to_bytes()) != 33:
            return False
        try:
            _seq, _stamp, gid = zenoh.ext.z_deserialize(tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], attachment)
        except zenoh.ZError:
            return False
        return len(gid) == 16

    def messages(self, name: str) -> list[tuple[float, object]]:
        with self._lock:
            return list(self.received[name])

    def graph(self) -> list[str]:
        """The liveliness tokens of the ROS graph (what ``ros2 node/topic list`` read)."""
        replies = self.session.liveliness().get(f"@ros2_lv/{self.domain_id}/**", timeout=2.0)
        return sorted(str(reply.ok.key_expr) for reply in replies if reply.ok is not None)

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        for publisher in self._publishers.values():
            publisher.undeclare()
        self.session.close()

    def __enter__(self) -> StandIn:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- ROS messages, built with rosbags -------------------------------------------------------------
def stamp(ns: int):  # noqa: ANN201
    return STORE.types["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int, frame_id: str):  # noqa: ANN201
    return STORE.types["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame_id)


def image(ns: int, encoding: str, pixels, frame_id: str = "camera_color_optical_frame"):  # noqa: ANN001, ANN201
    import numpy as np
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).reshape(height, -1).view(np.uint8)
    return STORE.types["sensor_msgs/msg/Image"](
        header=header(ns, frame_id), height=height, width=width, encoding=encoding, is_bigendian=0,
        step=data.shape[1], data=data.reshape(-1))


def camera_info(ns: int, fx: float, fy: float, cx: float, cy: float, width: int, height: int):  # noqa: ANN201
    import numpy as np
    roi = STORE.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                           do_rectify=False)
    return STORE.types["sensor_msgs/msg/CameraInfo"](
        header=header(ns, "camera_color_optical_frame"), height=height, width=width,
        distortion_model="plumb_bob", d=np.zeros(5), k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=float),
        r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0, roi=roi)


def odometry(ns: int, x: float, y: float, yaw: float):  # noqa: ANN201
    import math

    import numpy as np
    t = STORE.types
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))
    vec = t["geometry_msgs/msg/Vector3"]
    twist = t["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    return t["nav_msgs/msg/Odometry"](
        header=header(ns, "odom"), child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.eye(6).ravel() * 0.01),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def slam_pose(ns: int, x: float, y: float, yaw: float):  # noqa: ANN201
    """``PoseWithCovarianceStamped`` in ``map``, as slam_toolbox publishes on ``pose``."""
    odom = odometry(ns, x, y, yaw)
    return STORE.types["geometry_msgs/msg/PoseWithCovarianceStamped"](header=header(ns, "map"), pose=odom.pose)
