"""A viewer on the in-memory bus, and a scripted run to feed it."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from services.sim.render_file import render_messages
from services.sim.simulation import SimSettings
from services.viewer.service import ViewerSettings, run_viewer
from shared.keys import Topic
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import Box, Health, Message, TargetPose, TargetTrack, VelocityCommand


@dataclass
class RunningViewer:
    bus: MemoryBus
    http_port: int
    ws_port: int | None
    stopping: threading.Event

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"


@pytest.fixture
def viewer() -> Iterator[RunningViewer]:
    bus = MemoryBus()
    stopping = threading.Event()
    ports: list[tuple[int, int | None]] = []
    settings = ViewerSettings(http_port=0, ws_port=0)
    thread = threading.Thread(target=run_viewer, args=(bus, settings, stopping, Counters(), lambda *p: ports.append(p)),
                              daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not ports and time.monotonic() < deadline and thread.is_alive():
        time.sleep(0.01)
    assert ports, "the viewer did not start"
    yield RunningViewer(bus, ports[0][0], ports[0][1], stopping)
    stopping.set()
    thread.join(10)
    assert not thread.is_alive()
    bus.close()


def track(seq: int, pl: int, stamp_ns: int) -> TargetTrack:
    return TargetTrack(stamp_ns=stamp_ns, seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=250 + seq % 20, y=120, w=90, h=220),
                       center=(295.0 + seq % 20, 230.0), depth_m=2.0 + 0.01 * seq, psr=10.0 + seq % 7,
                       psr_aver=11.0, pl=pl, learned=pl == 0, latency_ms=12.0)  # type: ignore[arg-type]


def scripted_run(bus: MemoryBus, seconds: float = 1.0) -> list[tuple[Topic, Message]]:
    """Frames, truth and poses of a simulated scenario, with a track, a command, a target pose and health
    after every frame (the tracker's PL cycles 0, 0, 1, 2)."""
    keys = bus.keys
    out: list[tuple[Topic, Message]] = []
    for topic, message in render_messages("distractor", 1, SimSettings(), keys, duration_s=seconds):
        out.append((topic, message))
        if topic.key == keys.slam_pose.key:
            seq, stamp = message.seq, message.stamp_ns
            out.append((keys.tracks, track(seq, (0, 0, 1, 2)[seq % 4], stamp)))
            out.append((keys.cmd_vel, VelocityCommand(stamp_ns=stamp, seq=seq, linear=0.3, angular=-0.1,
                                                      reason="following")))
            out.append((keys.target_pose, TargetPose(stamp_ns=stamp, seq=seq, frame_seq=seq, robot_x=2.0, robot_y=0.1,
                                                     map_x=message.x + 2.0 + 0.1 * seq, map_y=message.y, pl=0)))
            out.append((keys.health("tracker"), Health(stamp_ns=stamp, seq=seq, service="tracker", state="running",
                                                       frames_in=seq, frames_out=seq, dropped=0, rejected=0)))
    return out


def publish(bus: MemoryBus, messages: list[tuple[Topic, Message]]) -> None:
    for topic, message in messages:
        with bus.publisher(topic) as publisher:
            publisher.put(message)
