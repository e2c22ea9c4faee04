"""The bus, live, on foxglove-sdk's WebSocket server (Foxglove connects to ``ws://host:8765``).

The channels are those of a recording (``shared.recording.foxglove_codec`` and
``foxglove_view``): JSON messages with their schemas, the colour frame as JPEG, depth as 16UC1,
calibration, box annotations, poses, transforms, routes. Images are the costly part: a frame is
encoded only for the channels a client subscribed to (none connected: no JPEG at all), at most
``max_frame_hz`` (depth at most ``max_depth_hz``); every other message goes out as it comes.
"""

from __future__ import annotations

import logging
import threading
import time

import foxglove
from foxglove.messages import CameraCalibration, CompressedImage, RawImage

from shared.recording import foxglove_codec as fx
from shared.recording.foxglove_view import FoxgloveView
from shared.schemas import Message, RGBDFrame

log = logging.getLogger("humanfollow.viewer")


class LiveFoxglove:
    """A foxglove-sdk WebSocket server and the channels the bus messages are logged to."""

    def __init__(self, host: str, port: int, max_frame_hz: float = 15.0, max_depth_hz: float = 5.0,
                 jpeg_quality: int = 80, name: str = "humanfollow") -> None:
        self.context = foxglove.Context()
        # no capabilities: clients can subscribe, never publish (no ClientPublish) nor call services
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context, capabilities=[])
        self.port = self.server.port
        self.max_frame_hz = max_frame_hz
        self.max_depth_hz = max_depth_hz
        self.jpeg_quality = jpeg_quality
        self._view = FoxgloveView()
        self._channels: dict[tuple[str, str], foxglove.Channel] = {}
        self._json_topics: set[str] = set()
        self._last_frame = 0.0
        self._last_depth = 0.0
        self._lock = threading.Lock()
        self.logged = 0
        log.info("foxglove WebSocket server on ws://%s:%d", host, self.port)

    def publish(self, key: str, message: Message) -> None:
        """Log ``message`` (from bus key ``key``) on its channels; images only if a client subscribed."""
        stamp = time.time_ns()
        if isinstance(message, RGBDFrame):
            items = self._frame_items(key, message, stamp)
        else:
            items = fx.message_items(key, message, stamp) + self._view.items(key, message, stamp)
        with self._lock:
            for item in items:
                self._log(item)

    def _frame_items(self, key: str, frame: RGBDFrame, stamp: int) -> list[fx.Item]:
        """A frame's items, encoding only what someone watches (no client: no JPEG, no copy)."""
        now = time.monotonic()
        if now - self._last_frame < 1.0 / self.max_frame_hz:
            return []
        self._last_frame = now
        color, depth = f"{key}/{fx.COLOR}", f"{key}/{fx.DEPTH}"
        with self._lock:
            for topic, schema in ((color, CompressedImage), (depth, RawImage),
                                  (f"{key}/{fx.CALIBRATION}", CameraCalibration)):
                self._protobuf_channel(topic, schema.get_schema())
            watched = {topic for (topic, _), channel in self._channels.items() if channel.has_sinks()}
        items: list[fx.Item] = []
        if key in watched or color in watched or f"{key}/{fx.CALIBRATION}" in watched:
            items = [i for i in fx.message_items(key, frame.model_copy(update={"depth": None}), stamp, "jpeg",
                                                 self.jpeg_quality) if i.topic != depth]
            if key not in self._json_topics:  # the metadata channel exists once a frame went out
                self._json_topics.add(key)
        if depth in watched and frame.depth is not None and now - self._last_depth >= 1.0 / self.max_depth_hz:
            self._last_depth = now
            items.append(fx.Item(depth, RawImage.get_schema().name,
                                 fx.depth_image(frame.depth, frame.stamp_ns, frame.frame_id, "16UC1"), stamp))
        if not items and key not in self._json_topics:
            # advertise the frame's metadata channel so that clients can find it before subscribing
            items = [fx.message_items(key, frame.model_copy(update={"depth": None}), stamp, "jpeg", 10)[0]]
            self._json_topics.add(key)
        return items

    def _protobuf_channel(self, topic: str, schema: foxglove.Schema) -> foxglove.Channel:
        channel = self._channels.get((topic, schema.name))
        if channel is None:
            channel = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=self.context)
            self._channels[(topic, schema.name)] = channel
        return channel

    def _log(self, item: fx.Item) -> None:
        channel = self._channels.get((item.topic, item.schema_name))
        if channel is None:
            if item.is_json:
                channel = self._channels[(item.topic, item.schema_name)] = fx.channel_for(item, self.context)
            else:
                channel = self._protobuf_channel(item.topic, type(item.message).get_schema())
        channel.log(item.message if item.is_json else item.message.encode(), log_time=item.log_time_ns)
        self.logged += 1

    def close(self) -> None:
        self.server.stop()
        for channel in self._channels.values():
            channel.close()
