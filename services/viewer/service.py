"""The viewer's bus adapter: subscribes, never publishes anything but its own health.

Frames, tracks, commands, poses, every service's health and liveliness feed ``ViewerState``
(the page) and, when enabled, ``LiveFoxglove`` (the WebSocket server). Small messages are
handed on in the bus callback; frames are picked up by the main loop (the latest only, at most
``LiveFoxglove.max_frame_hz``), so a slow JPEG encode never holds up the bus. The viewer holds
no publisher: it cannot command the robot (``motion/cmd_vel``) or re-target the tracker.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from contextlib import ExitStack

from pydantic import BaseModel, ConfigDict, Field

from services.viewer.http import PageServer
from services.viewer.live import LiveFoxglove
from services.viewer.state import ViewerState
from shared.bus import ZenohBus
from shared.keys import Topic
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import Message, RGBDFrame

log = logging.getLogger("humanfollow.viewer")


class ViewerSettings(BaseModel):
    """Where the page and the Foxglove server listen, and how much they send."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    host: str = Field(default="127.0.0.1", description="address the page and the WebSocket server bind to")
    http_port: int = Field(default=8080, ge=0, le=65535, description="the page's port (0 = any free port)")
    ws_port: int = Field(default=8765, ge=0, le=65535, description="foxglove WebSocket port (0 = any free port)")
    foxglove: bool = Field(default=True, description="serve the channels over foxglove-sdk's WebSocket server")
    max_frame_hz: float = Field(default=15.0, gt=0, description="colour frames sent to Foxglove per second, at most")
    max_depth_hz: float = Field(default=5.0, gt=0, description="depth images sent to Foxglove per second, at most")
    jpeg_quality: int = Field(default=80, ge=1, le=100, description="JPEG quality of the page and the live stream")
    history_s: float = Field(default=20.0, gt=0, description="seconds of indicator curves on the page")
    stale_after_s: float = Field(default=1.6, gt=0,
                                 description="a service whose health is older than this shows as down")


def run_viewer(bus: ZenohBus | MemoryBus, settings: ViewerSettings, stopping: threading.Event,
               counters: Counters, on_ready: Callable[[int, int | None], None] | None = None) -> int:
    """Serve until ``stopping``; ``on_ready(http_port, ws_port)`` once both listen (tests use port 0)."""
    state = ViewerState(history_s=settings.history_s, stale_after_s=settings.stale_after_s,
                        jpeg_quality=settings.jpeg_quality)
    keys = bus.keys
    with ExitStack() as stack:
        page: PageServer | None = None
        try:
            page = PageServer(state, settings.host, settings.http_port)
        except OSError as error:  # a port in use must not crash-loop the launch the viewer is part of
            log.error("viewer: no page: cannot listen on %s:%d (%s)", settings.host, settings.http_port, error)
        else:
            stack.callback(page.close)
        live = None
        if settings.foxglove:
            try:
                live = LiveFoxglove(settings.host, settings.ws_port, settings.max_frame_hz, settings.max_depth_hz,
                                    settings.jpeg_quality)
            except (OSError, RuntimeError) as error:
                log.error("viewer: no Foxglove server: cannot listen on %s:%d (%s)", settings.host,
                          settings.ws_port, error)
            else:
                stack.callback(live.close)
        if page is None and live is None:
            log.error("viewer: nothing to serve; waiting for the stop signal")

        def feed(topic: Topic, on_state) -> None:  # type: ignore[no-untyped-def]
            def handle(message: Message) -> None:
                counters.frames_in += 1
                on_state(message)
                if live is not None and not isinstance(message, RGBDFrame):
                    live.publish(topic.key if "*" not in topic.key else _health_key(keys, message), message)

            stack.enter_context(bus.subscribe(topic, handle))

        feed(keys.frames, state.on_frame)
        feed(keys.tracks, state.on_track)
        feed(keys.cmd_vel, state.on_command)
        feed(keys.slam_pose, state.on_robot_pose)
        feed(keys.odometry, state.on_robot_pose)
        feed(keys.target_pose, state.on_target_pose)
        feed(keys.all_health, state.on_health)
        stack.enter_context(bus.watch_alive(state.on_alive))
        log.info("viewer: page %s · Foxglove %s",
                 f"http://{settings.host}:{page.port}/" if page else "off",
                 f"ws://{settings.host}:{live.port}" if live else "off")
        if on_ready is not None:
            on_ready(page.port if page else 0, live.port if live else None)
        sent_seq = -1
        while not stopping.wait(1.0 / settings.max_frame_hz if live else 0.2):
            frame = state.latest_frame()
            if live is not None and frame is not None and frame.seq != sent_seq:
                sent_seq = frame.seq
                live.publish(keys.frames.key, frame)
                counters.frames_out += 1
    return 0


def _health_key(keys, message: Message) -> str:  # type: ignore[no-untyped-def]
    service = getattr(message, "service", "unknown")
    return keys.health(service).key
