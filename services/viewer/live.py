"""The bus, live, on foxglove-sdk's WebSocket server (Foxglove connects to ``ws://host:8765``).

The channels are those of a recording (``services.recorder.foxglove_codec`` and
``foxglove_view``): JSON messages with their schemas, the colour frame as JPEG, depth as 16UC1,
calibration, box annotations, poses, transforms, routes. Images are the costly part, so frames
go out at most ``max_frame_hz`` (depth at most ``max_depth_hz``); every other message goes out
as it comes. The server only forwards a channel to the clients that subscribed to it.
"""

from __future__ import annotations

import logging
import threading
import time

import foxglove

from services.recorder import foxglove_codec as fx
from services.recorder.foxglove_view import FoxgloveView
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
        self._last_frame = 0.0
        self._last_depth = 0.0
        self._lock = threading.Lock()
        self.logged = 0
        log.info("foxglove WebSocket server on ws://%s:%d", host, self.port)

    def publish(self, key: str, message: Message) -> None:
        now = time.monotonic()
        if isinstance(message, RGBDFrame):
            if now - self._last_frame < 1.0 / self.max_frame_hz:
                return
            self._last_frame = now
            if message.depth is not None and now - self._last_depth < 1.0 / self.max_depth_hz:
                message = message.model_copy(update={"depth": None})
            elif message.depth is not None:
                self._last_depth = now
        stamp = time.time_ns()
        items = fx.message_items(key, message, stamp, "jpeg", self.jpeg_quality) + self._view.items(key, message, stamp)
        with self._lock:
            for item in items:
                self._log(item)

    def _log(self, item: fx.Item) -> None:
        channel = self._channels.get((item.topic, item.schema_name))
        if channel is None:
            if item.is_json:
                schema = foxglove.Schema(name=item.schema_name, encoding="jsonschema",
                                         data=fx.json_schema(item.schema_name))
                channel = foxglove.Channel(item.topic, schema=schema, message_encoding="json", context=self.context)
            else:
                channel = foxglove.Channel(item.topic, schema=type(item.message).get_schema(),
                                           message_encoding="protobuf", context=self.context)
            self._channels[(item.topic, item.schema_name)] = channel
        channel.log(item.message if item.is_json else item.message.encode(), log_time=item.log_time_ns)
        self.logged += 1

    def close(self) -> None:
        self.server.stop()
        for channel in self._channels.values():
            channel.close()
