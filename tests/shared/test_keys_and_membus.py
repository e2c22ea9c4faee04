"""Keys are namespaced and validated; the in-memory bus behaves like the Zenoh bus."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from shared.bus import BusError
from shared.keys import Keys
from shared.membus import MemoryBus, key_matches
from shared.runtime import ServiceRuntime
from shared.schemas import Ack, Box, CameraIntrinsics, RGBDFrame, TargetInit, VelocityCommand
from shared.settings import BusSettings


def test_keys_are_namespaced_per_robot() -> None:
    keys = Keys("r2")
    assert keys.frames.key == "humanfollow/r2/camera/frame"
    assert keys.tracks.key == "humanfollow/r2/tracker/track"
    assert keys.health("reid").key == "humanfollow/r2/reid/health"
    assert keys.service_of(keys.alive("motion")) == "motion"
    all_keys = [getattr(keys, name) for name in dir(Keys)
                if isinstance(getattr(Keys, name), property)]
    key_strings = [k if isinstance(k, str) else k.key for k in all_keys]
    assert len(set(key_strings)) == len(key_strings)
    assert all(k.startswith("humanfollow/r2/") for k in key_strings)


@pytest.mark.parametrize("bad", ["", "a/b", "robot*", "has space", "x$y"])
def test_bad_robot_ids_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="invalid key segment"):
        Keys(bad)


@pytest.mark.parametrize(("expr", "key", "match"), [
    ("a/b/c", "a/b/c", True), ("a/*/c", "a/b/c", True), ("a/*", "a/b/c", False),
    ("a/**", "a/b/c", True), ("a/**/c", "a/c", True), ("a/b", "a/b/c", False),
])
def test_key_matching(expr: str, key: str, match: bool) -> None:
    assert key_matches(expr, key) is match


def _cmd(seq: int) -> VelocityCommand:
    return VelocityCommand(stamp_ns=seq, seq=seq, linear=0.1 * seq, angular=0.0, reason="following")


def test_latest_keeps_only_newest_and_counts_drops() -> None:
    bus = MemoryBus()
    with bus.latest(bus.keys.cmd_vel) as latest, bus.publisher(bus.keys.cmd_vel) as pub:
        assert not latest.waiting
        for seq in range(5):
            pub.put(_cmd(seq))
        assert latest.waiting
        assert latest.get(0).seq == 4
        assert not latest.waiting and latest.get(0) is None
        assert (latest.received, latest.dropped) == (5, 4)


def test_queue_keeps_order_and_rejects_garbage() -> None:
    bus = MemoryBus()
    with bus.queue(bus.keys.cmd_vel, maxsize=3) as queue, bus.publisher(bus.keys.cmd_vel) as pub:
        pub.put(_cmd(0))
        bus.put_raw(bus.keys.cmd_vel.key, b"\xff garbage")
        for seq in range(1, 4):
            pub.put(_cmd(seq))
        assert [m.seq for m in queue.drain()] == [1, 2, 3]
        assert queue.dropped == 1
        assert bus.rejected == 1


def test_publisher_refuses_the_wrong_type() -> None:
    bus = MemoryBus()
    with pytest.raises(TypeError, match="carries VelocityCommand"):
        bus.publisher(bus.keys.cmd_vel).put(Ack(stamp_ns=0, seq=0, ok=True))


def test_request_reply_and_missing_service() -> None:
    bus = MemoryBus()
    request = TargetInit(stamp_ns=0, seq=0, frame_seq=1, box=Box(x=0, y=0, w=5, h=5), source="operator")
    with pytest.raises(BusError, match="nobody serves"):
        bus.request(bus.keys.tracker_init, request)
    with bus.serve(bus.keys.tracker_init, lambda r: Ack(stamp_ns=0, seq=0, ok=True, detail=str(r.frame_seq))):
        assert bus.request(bus.keys.tracker_init, request).detail == "1"


def test_runtime_declares_liveliness_and_reports_health() -> None:
    bus = MemoryBus()
    events: list[tuple[str, bool]] = []
    with bus.watch_alive(lambda name, alive: events.append((name, alive))), \
            bus.queue(bus.keys.health("probe")) as health:
        with ServiceRuntime("probe", BusSettings(), bus=bus, health_period=0.05,
                            handle_signals=False) as rt:
            rt.counters.frames_in = 3
            first = health.get(1.0)
            assert first is not None and first.service == "probe"
            assert any(h.frames_in == 3 for h in [health.get(1.0) for _ in range(3)] if h)
        assert events == [("probe", True), ("probe", False)]
        assert [h.state for h in health.drain()][-1] == "stopping"


def test_latest_get_wakes_when_a_frame_arrives() -> None:
    bus = MemoryBus()
    small = CameraIntrinsics(fx=5, fy=5, cx=2, cy=2, width=4, height=4)
    frame = RGBDFrame(stamp_ns=1, seq=1, intrinsics=small, rgb=np.zeros((4, 4, 3), np.uint8))
    with bus.latest(bus.keys.frames) as latest, bus.publisher(bus.keys.frames) as pub:
        timer = threading.Timer(0.05, pub.put, (frame,))
        timer.start()
        got = latest.get(2.0)
        timer.join()
    assert got is not None and got.seq == 1
