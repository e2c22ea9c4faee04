"""The camera adapter on the in-memory bus: frames, truth, pacing, compression, damaged input."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from services.camera.datasets import OtbSource, PtbSource
from services.camera.service import CameraSettings, run_camera
from shared.membus import MemoryBus
from shared.runtime import Counters
from tests.services.camera.fixtures import depth_pattern, make_otb, make_ptb, pattern


def _run(bus, source, **settings):
    return run_camera(bus, source, CameraSettings(source=source.name, **settings), threading.Event(), Counters())


def test_publishes_frames_and_truth_with_matching_seq(tmp_path) -> None:
    bus = MemoryBus()
    with bus.queue(bus.keys.frames) as frames, bus.queue(bus.keys.ground_truth) as truths:
        assert _run(bus, OtbSource(make_otb(tmp_path / "s", frames=5)), rate_hz=0) == 0
        got, truth = frames.drain(), truths.drain()
    assert [f.seq for f in got] == [0, 1, 2, 3, 4]
    assert all(f.depth is None and f.rgb.shape == (48, 64, 3) for f in got)
    assert [t.frame_seq for t in truth] == [0, 1, 2, 3, 4]
    assert truth[4].target_box is None and truth[4].visible_fraction == 0.0
    assert truth[0].target_box.x == 10.0 and truth[0].visible_fraction == 1.0
    assert all(b.stamp_ns > a.stamp_ns for a, b in zip(got, got[1:]))


def test_source_timing_paces_frames(tmp_path) -> None:
    bus = MemoryBus()
    arrivals = []
    with bus.subscribe(bus.keys.frames, lambda _frame: arrivals.append(time.monotonic())):
        assert _run(bus, OtbSource(make_otb(tmp_path / "s", frames=7)), rate_hz=50.0) == 0
    gaps = np.diff(arrivals)
    assert len(arrivals) == 7 and abs(np.median(gaps) - 0.02) < 0.005


def test_compressed_transport_keeps_depth_exact(tmp_path) -> None:
    bus = MemoryBus()
    with bus.queue(bus.keys.frames) as frames:
        assert _run(bus, PtbSource(make_ptb(tmp_path / "p", frames=3)), rate_hz=0, compress=True) == 0
        got = frames.drain()
    assert len(got) == 3
    assert np.array_equal(got[2].depth, depth_pattern(2))          # zstd: lossless
    assert np.abs(got[2].rgb.astype(int) - pattern(2)).mean() < 6  # JPEG: close
    assert got[0].intrinsics.fx == 520.0


def test_damaged_image_publishes_good_frames_then_fails(tmp_path, caplog) -> None:
    root = make_otb(tmp_path / "s", frames=5)
    broken = root / "img" / "0004.jpg"
    broken.write_bytes(broken.read_bytes()[:100])
    bus = MemoryBus()
    with caplog.at_level(logging.ERROR), bus.queue(bus.keys.frames) as frames:
        assert _run(bus, OtbSource(root), rate_hz=0) == 1
        got = frames.drain()
    assert [f.seq for f in got] == [0, 1, 2]
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "0004.jpg: frame 3" in errors[0].getMessage() and errors[0].exc_info is None


def test_max_frames_and_stop(tmp_path) -> None:
    bus = MemoryBus()
    with bus.queue(bus.keys.frames) as frames:
        assert _run(bus, OtbSource(make_otb(tmp_path / "s", frames=5)), rate_hz=0, max_frames=2) == 0
        assert len(frames.drain()) == 2
    stopping = threading.Event()
    stopping.set()
    with bus.queue(bus.keys.frames) as frames:
        settings = CameraSettings(source="otb", rate_hz=0)
        assert run_camera(bus, OtbSource(make_otb(tmp_path / "t", frames=3)), settings, stopping, Counters()) == 0
        assert frames.drain() == []


def test_recording_source_frames_truth_and_compressed_payloads(tmp_path) -> None:
    from services.camera.mcap_source import RecordingSource
    from shared.codec import encode
    from shared.keys import Keys
    from shared.recording.mcapfile import RecordingWriter, WriterSettings
    from shared.schemas import Box, GroundTruth
    from tests.services.camera.fixtures import frame_message

    keys = Keys("robot1")
    path = tmp_path / "rec.mcap"
    writer = RecordingWriter(WriterSettings(codec="raw", path=path))
    for index in range(3):
        frame = frame_message(index)
        writer.write(keys.frames.key, encode(frame, compress=index == 1), "rgbd_frame", index, frame.stamp_ns)
        if index != 2:
            truth = GroundTruth(stamp_ns=frame.stamp_ns, seq=index, frame_seq=index,
                                target_box=Box(x=index, y=2, w=3, h=4) if index == 0 else None, visible_fraction=1.0)
            writer.write(keys.ground_truth.key, encode(truth), "ground_truth", index, frame.stamp_ns)
    writer.close()
    frames = list(RecordingSource(path))
    assert [f.index for f in frames] == [0, 1, 2]
    assert np.array_equal(frames[0].rgb, pattern(0)) and np.array_equal(frames[1].depth, depth_pattern(1))
    assert np.abs(frames[1].rgb.astype(int) - pattern(1)).mean() < 6  # the JPEG-compressed one
    assert frames[0].truth.target_box.x == 0 and frames[1].truth.target_box is None and frames[2].truth is None
    assert frames[2].time_ns - frames[0].time_ns == 66_000_000  # paced by the recorded stamps


def test_pacer_moves_on_after_a_stall_instead_of_bursting() -> None:
    from services.camera.frames import SourceFrame
    from services.camera.service import Pacer

    pacer = Pacer(rate_hz=100.0, live=False)
    frame = SourceFrame(0, 0, pattern(0), None, None)  # type: ignore[arg-type]
    first = pacer.due(frame, 0)
    assert abs(pacer.due(frame, 1) - first - 0.01) < 1e-9
    time.sleep(0.3)  # a stall of 30 frame periods
    late = pacer.due(frame, 2)
    assert late >= time.monotonic() - 0.001  # released now, not 0.28 s in the past
    assert abs(pacer.due(frame, 3) - late - 0.01) < 1e-6
