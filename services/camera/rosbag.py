"""ROS 1 (``.bag``) and ROS 2 (folder, sqlite3 or MCAP storage) bags as a camera source.

Read with the pure-Python ``rosbags`` package, no ROS install. The colour topic is a
``sensor_msgs/Image`` (rgb8, bgr8, rgba8, bgra8, mono8) or ``sensor_msgs/CompressedImage``; the
depth topic a ``sensor_msgs/Image`` in ``16UC1``/``mono16`` (millimetres) or ``32FC1`` (metres,
converted to millimetres; NaN/inf/<=0 become 0 = no reading). Depth must be registered to colour
(e.g. RealSense ``aligned_depth_to_color``): a size mismatch is an error. Intrinsics come from
the colour ``CameraInfo`` (``K``), else the nominal pinhole. Topics are picked automatically
(the Image topic whose name contains "depth" is depth, the other colour) unless given.
Each colour frame is paired with the depth message nearest in header time within
``pair_tolerance_ns``; a colour frame without such a depth message gets ``depth=None``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.typesys import Stores, get_typestore

from services.camera.frames import SourceError, SourceFrame, nominal_intrinsics
from shared.rosimage import COMPRESSED, IMAGE, INFO, colour_to_rgb, depth_to_mm
from shared.schemas import CameraIntrinsics


@dataclass
class _CameraInfo:
    """The latest CameraInfo message and the intrinsics made from it (for one image size)."""

    msg: object = None
    intrinsics: CameraIntrinsics | None = None
    key: tuple[int, tuple[int, ...]] | None = None


@dataclass
class _Raw:
    stamp_ns: int
    msg: object
    msgtype: str
    ordinal: int


# rosbags builds its message classes at run time: their fields are read untyped (Any)
def _stamp(msg: Any, fallback_ns: int) -> int:
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else fallback_ns


class RosbagSource:
    """Colour (+ depth) frames of a ROS bag, paired by header timestamp."""

    live = False

    def __init__(
        self, path: str | Path, colour_topic: str | None = None, depth_topic: str | None = None,
        pair_tolerance_ns: int = 20_000_000,
    ) -> None:
        self.path = Path(path)
        self.name = f"rosbag:{self.path}"
        self.pair_tolerance_ns = pair_tolerance_ns
        try:
            self.reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            self.reader.open()
        except Exception as error:  # rosbags raises many unrelated types for unreadable bags
            raise SourceError(self.path, None, f"not a readable ROS bag: {error}") from None
        images = [c for c in self.reader.connections if c.msgtype in (IMAGE, COMPRESSED)]
        colour = self._pick(images, colour_topic, want_depth=False)
        assert colour is not None  # for colour, _pick raises rather than finding nothing
        self.colour = colour
        depth = self._pick([c for c in images if c.msgtype == IMAGE], depth_topic, want_depth=True)
        self.depth = depth if depth_topic or (depth and depth.topic != self.colour.topic) else None
        infos = [c for c in self.reader.connections if c.msgtype == INFO]
        prefix = self.colour.topic.rsplit("/", 1)[0]
        same_camera = [c for c in infos if c.topic.rsplit("/", 1)[0] == prefix]
        self.info = (same_camera or infos)[0] if infos else None

    def _pick(self, images: list[Connection], topic: str | None, want_depth: bool) -> Connection | None:
        if topic is not None:
            found = [c for c in images if c.topic == topic]
            if not found:
                raise SourceError(self.path, None, f"no image topic {topic!r} (have {[c.topic for c in images]})")
            return found[0]
        matching = [c for c in images if ("depth" in c.topic.lower()) == want_depth]
        if not matching:
            if want_depth:
                return None
            raise SourceError(self.path, None, "no colour sensor_msgs/Image or CompressedImage topic")
        return sorted(matching, key=lambda c: c.topic)[0]

    def _intrinsics(self, msg: object, width: int, height: int) -> CameraIntrinsics:
        k = getattr(msg, "k", None) if msg is not None else None
        if k is None and msg is not None:
            k = getattr(msg, "K", None)
        if k is None or float(k[0]) <= 0 or float(k[4]) <= 0:
            return nominal_intrinsics(width, height)
        return CameraIntrinsics(fx=float(k[0]), fy=float(k[4]), cx=float(k[2]), cy=float(k[5]),
                                width=width, height=height)

    def _records(self) -> Iterator[tuple[str, _Raw]]:
        wanted = [c for c in (self.colour, self.depth, self.info) if c is not None]
        ordinal = 0
        try:
            for connection, bag_time, rawdata in self.reader.messages(connections=wanted):
                kind = "info" if connection is self.info else "depth" if connection is self.depth else "colour"
                msg = self.reader.deserialize(rawdata, connection.msgtype)
                yield kind, _Raw(_stamp(msg, bag_time), msg, connection.msgtype, ordinal)
                if kind == "colour":
                    ordinal += 1
        except Exception as error:  # deserialisation/storage errors of a damaged bag
            raise SourceError(self.path, ordinal, f"unreadable bag record: {error}") from None

    def __iter__(self) -> Iterator[SourceFrame]:
        pending: deque[_Raw] = deque()
        depth_window: deque[_Raw] = deque(maxlen=2)
        state = _CameraInfo()
        for kind, raw in self._records():
            if kind == "info":
                state.msg = raw.msg
            elif kind == "colour":
                pending.append(raw)
                if self.depth is None:
                    yield self._frame(pending.popleft(), None, state)
            else:
                depth_window.append(raw)
                while pending and pending[0].stamp_ns <= raw.stamp_ns:
                    colour = pending.popleft()
                    yield self._frame(colour, self._nearest(colour, depth_window), state)
        while pending:
            colour = pending.popleft()
            yield self._frame(colour, self._nearest(colour, depth_window), state)

    def _nearest(self, colour: _Raw, candidates: deque[_Raw]) -> _Raw | None:
        best = min(candidates, key=lambda d: abs(d.stamp_ns - colour.stamp_ns), default=None)
        if best is None or abs(best.stamp_ns - colour.stamp_ns) > self.pair_tolerance_ns:
            return None
        return best

    def _frame(self, colour: _Raw, depth: _Raw | None, state: _CameraInfo) -> SourceFrame:
        try:
            rgb = colour_to_rgb(colour.msg, colour.msgtype)
            depth_mm = depth_to_mm(depth.msg) if depth is not None else None
        except ValueError as error:
            raise SourceError(self.path, colour.ordinal, str(error)) from None
        if depth_mm is not None and depth_mm.shape != rgb.shape[:2]:
            raise SourceError(self.path, colour.ordinal,
                              f"depth {depth_mm.shape} is not registered to colour {rgb.shape[:2]}")
        cache_key = (id(state.msg), rgb.shape[:2])
        if state.intrinsics is None or state.key != cache_key:
            state.intrinsics = self._intrinsics(state.msg, rgb.shape[1], rgb.shape[0])
            state.key = cache_key
        return SourceFrame(colour.ordinal, colour.stamp_ns, rgb, depth_mm, state.intrinsics, None)

    def close(self) -> None:
        self.reader.close()
