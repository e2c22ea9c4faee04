"""Lockstep replay and the tracker's target: the recording's own TargetInit starts it, and a
tracker that never answers does not make the replay look hung (in-memory bus, no Zenoh)."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import pytest

from services.replay.service import ReplaySettings, first_target_init, run_replay
from shared.codec import decode, encode
from shared.keys import Keys
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.runtime import Counters
from shared.schemas import Box, TargetInit, TargetTrack
from tests.services.camera.fixtures import frame_message

KEYS = Keys("robot1")
INIT = TargetInit(stamp_ns=1, seq=1, frame_seq=4, box=Box(x=2, y=2, w=8, h=8), source="reid")


def _track(frame_seq: int) -> TargetTrack:
    return TargetTrack(stamp_ns=1, seq=frame_seq, frame_seq=frame_seq, track_id=0, box=Box(x=1, y=1, w=2, h=2),
                       center=(2.0, 2.0), depth_m=-1.0, psr=10.0, psr_aver=10.0, pl=0, learned=True, latency_ms=1.0)


def _record(path: Path, frames: int, init_after: int | None) -> None:
    """Frames 0..frames-1, 1 s apart; the init for frame 4 recorded after frame ``init_after`` (as re-id
    answers a few frames late)."""
    writer = RecordingWriter(WriterSettings(codec="raw", path=path))
    for index in range(frames):
        writer.write(KEYS.frames.key, encode(frame_message(index)), "rgbd_frame", (5 + index) * 10**9, index)
        if index == init_after:
            writer.write(KEYS.target_init.key, encode(INIT), "target_init", (5 + index) * 10**9 + 1, 0)
    writer.close()


class FakeTracker:
    """Answers every frame once it has a target, none before (as services.tracker does)."""

    def __init__(self, bus: MemoryBus) -> None:
        self.tracks = bus.publisher(KEYS.tracks)
        self.got: list[str] = []
        self.target = False

    def __call__(self, key: str, payload: bytes, _kind: object) -> None:
        message = decode(payload)
        if isinstance(message, TargetInit):
            self.got.append(f"init {message.frame_seq}")
            self.target = True
        elif key == KEYS.frames.key:
            self.got.append(f"frame {message.seq}")
            if self.target:
                self.tracks.put(_track(message.seq))


def _replay(bus: MemoryBus, path: Path, **timeout: float) -> int:
    return run_replay(bus, ReplaySettings(files=(path,), lockstep=True, wait_subscribers_s=1.0, **timeout),
                      threading.Event(), Counters())


def test_the_recordings_target_init_goes_out_once_just_before_its_frame(tmp_path: Path) -> None:
    path = tmp_path / "rec.mcap"
    _record(path, 12, init_after=7)
    assert first_target_init((path,), KEYS.target_init.key).frame_seq == 4  # type: ignore[union-attr]
    bus = MemoryBus()
    tracker = FakeTracker(bus)
    started = time.monotonic()
    with bus.subscribe_raw("humanfollow/robot1/**", tracker):
        assert _replay(bus, path) == 0
    # frames 0-3 wait 0.1 s each for a tracker with no target, not the 5 s lockstep timeout
    assert time.monotonic() - started < 3.0
    wanted = [f"frame {i}" for i in range(4)] + ["init 4"] + [f"frame {i}" for i in range(4, 12)]
    assert [g for g in tracker.got if not g.startswith("track")] == wanted


def test_a_replay_without_a_target_says_so_within_a_second(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "rec.mcap"
    _record(path, 4, init_after=None)
    assert first_target_init((path,), KEYS.target_init.key) is None
    bus = MemoryBus()
    said: list[float] = []
    started = time.monotonic()

    class Clock(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if "no target" in record.getMessage():
                said.append(time.monotonic() - started)

    handler = Clock()
    logging.getLogger("humanfollow.replay").addHandler(handler)
    try:
        with caplog.at_level(logging.INFO, "humanfollow.replay"), \
                bus.subscribe_raw("humanfollow/robot1/**", FakeTracker(bus)):
            assert _replay(bus, path, lockstep_timeout_s=1.5) == 0
    finally:
        logging.getLogger("humanfollow.replay").removeHandler(handler)
    elapsed = time.monotonic() - started
    assert len(said) == 1 and 0.9 <= said[0] < 1.6, said
    warning = next(r.getMessage() for r in caplog.records if "no target" in r.getMessage())
    assert "init-box" in warning and "init-from-groundtruth" in warning and "re-id" in warning
    assert elapsed >= 3 * 0.5  # every frame still waited its whole lockstep timeout
