"""Replay on the in-memory bus: bytes, order, lockstep gating, exclusions, damaged files."""

from __future__ import annotations

import threading
import time

import numpy as np

from services.replay.player import Acks, Lockstep, OriginalTiming
from services.replay.service import ReplaySettings, run_replay
from shared.codec import decode, encode
from shared.keys import Keys
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordingReader
from shared.runtime import Counters
from shared.schemas import Box, TargetTrack
from tests.services.camera.fixtures import make_recording

KEYS = Keys("robot1")


def _track(frame_seq: int) -> TargetTrack:
    return TargetTrack(stamp_ns=1, seq=frame_seq, frame_seq=frame_seq, track_id=0, box=Box(x=1, y=1, w=2, h=2),
                       center=(2.0, 2.0), depth_m=-1.0, psr=10.0, psr_aver=10.0, pl=0, learned=True, latency_ms=1.0)


def _replay(bus, files, **settings) -> int:
    return run_replay(bus, ReplaySettings(files=tuple(files), wait_subscribers_s=1.0, **settings),
                      threading.Event(), Counters())


def test_original_timing_replays_bytes_in_order_with_gaps(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 8, KEYS.frames.key, gap_ns=20_000_000)
    bus = MemoryBus()
    got = []
    with bus.subscribe_raw("humanfollow/**", lambda key, payload, _kind: got.append((time.monotonic(), key, payload))):
        assert _replay(bus, [path]) == 0
    assert [(k, p) for _, k, p in got] == [(KEYS.frames.key, p) for p in payloads]
    gaps = np.diff([t for t, _, _ in got])
    assert abs(np.median(gaps) - 0.020) < 0.003


def test_rate_scales_the_gaps() -> None:
    timing = OriginalTiming(rate=4.0)
    first = timing.due(1_000_000_000)
    assert abs(timing.due(3_000_000_000) - first - 0.5) < 1e-9
    assert OriginalTiming(rate=0).due(9_000_000_000) <= time.monotonic()


def test_lockstep_waits_for_each_track_and_excludes_recorded_tracks(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    make_recording(path, 20, KEYS.frames.key, gap_ns=1_000_000_000)  # 19 s if timing were kept
    bus = MemoryBus()
    seen: list[int] = []
    tracks = bus.publisher(KEYS.tracks)
    answer_late = threading.Event()

    def consume(payload_key, payload, _kind):
        if payload_key == KEYS.tracks.key:
            return
        frame = decode(payload)
        seen.append(frame.seq)
        if frame.seq == 5:  # answered from another thread, 0.3 s later: frame 6 must wait
            threading.Timer(0.3, lambda: (answer_late.set(), tracks.put(_track(5)))).start()
        else:
            tracks.put(_track(frame.seq))

    start = time.monotonic()
    with bus.subscribe_raw(KEYS.frames.key, consume):
        assert _replay(bus, [path], lockstep=True) == 0
    elapsed = time.monotonic() - start
    assert seen == list(range(20)) and answer_late.is_set()
    assert 0.3 <= elapsed < 3.0


def test_lockstep_times_out_without_consumer_answers() -> None:
    acks = Acks()
    lockstep = Lockstep(acks, timeout_s=0.05)
    lockstep.released(3)
    start = time.monotonic()
    lockstep.before_frame(threading.Event())
    assert lockstep.timeouts == [3] and time.monotonic() - start >= 0.05
    acks.ack(10)  # a later frame's answer also releases an earlier one
    assert acks.wait(4, 0.01, threading.Event())


def test_exclude_keys_and_torn_file_exit_status(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 6, KEYS.frames.key, chunk_size=4096)
    data = path.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: data.rindex(payloads[-1]) + 10])
    bus = MemoryBus()
    got = []
    with bus.subscribe_raw("humanfollow/**", lambda key, payload, _kind: got.append(payload)):
        assert _replay(bus, [torn], rate=0) == 1  # replayed what was readable, then reported
        assert got == payloads[:5]
        got.clear()
        assert _replay(bus, [path], rate=0, exclude_keys=(KEYS.frames.key,)) == 0
        assert got == []
    assert list(RecordingReader(path))  # the source file is untouched
    assert _replay(bus, [tmp_path / "missing.mcap"]) == 1


def test_recorded_undecodable_payloads_are_replayed_too(tmp_path) -> None:
    from shared.recording.mcapfile import RecordingWriter, WriterSettings

    path = tmp_path / "rec.mcap"
    writer = RecordingWriter(WriterSettings(codec="raw", path=path))
    good = encode(_track(1))
    writer.write(KEYS.tracks.key, good, "target_track", 1, 1)
    writer.write(KEYS.tracks.key, b"\x01\x02", "", 2, 0)
    writer.close()
    bus = MemoryBus()
    got = []
    with bus.subscribe_raw("humanfollow/**", lambda key, payload, _kind: got.append(payload)):
        assert _replay(bus, [path], rate=0) == 0
    assert got == [good, b"\x01\x02"]
