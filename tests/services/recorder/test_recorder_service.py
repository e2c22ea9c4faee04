"""The recorder adapter on the in-memory bus: what it subscribes to, stamps, rotation, stop."""

from __future__ import annotations

import threading
import time

from services.recorder.service import RecorderSettings, run_recorder
from shared.codec import encode
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordingReader, WriterSettings, rotated_path
from shared.runtime import Counters
from shared.schemas import GroundTruth
from tests.services.camera.fixtures import frame_message


def _start(bus, settings):
    stopping, counters = threading.Event(), Counters()
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(run_recorder(bus, settings, stopping, counters)))
    thread.start()
    assert bus.wait_for_match(bus.keys.frames.key, 5.0)
    return stopping, counters, thread, result


def test_records_everything_of_the_robot_with_stamps_and_receive_times(tmp_path) -> None:
    bus = MemoryBus()
    path = tmp_path / "rec.mcap"
    stopping, counters, thread, result = _start(bus, RecorderSettings(writer=WriterSettings(codec="raw", path=path)))
    before = time.time_ns()
    with bus.publisher(bus.keys.frames) as frames:
        for index in range(3):
            frames.put(frame_message(index))
    bus.put_raw(bus.keys.tracks.key, b"\xc1 not msgpack")       # recorded, without schema
    bus.put_raw("humanfollow/robot2/camera/frame", encode(frame_message(9)))  # another robot: not recorded
    time.sleep(0.2)
    stopping.set()
    thread.join(5)
    assert result == [0] and counters.frames_out == 4
    messages = list(RecordingReader(path))
    assert [m.key for m in messages] == [bus.keys.frames.key] * 3 + [bus.keys.tracks.key]
    assert [m.schema_name for m in messages] == ["rgbd_frame"] * 3 + [""]
    assert [m.publish_time_ns for m in messages[:3]] == [frame_message(i).stamp_ns for i in range(3)]
    assert messages[3].publish_time_ns == 0
    assert all(before <= m.log_time_ns <= time.time_ns() for m in messages)
    assert messages[0].payload == encode(frame_message(0))


def test_key_selection_and_rotation_by_duration(tmp_path) -> None:
    bus = MemoryBus()
    path = tmp_path / "rec.mcap"
    writer = WriterSettings(codec="raw", path=path, max_duration_s=0.15, chunk_size=1024)
    stopping, _counters, thread, result = _start(bus, RecorderSettings(writer=writer, key_exprs=(bus.keys.frames.key,)))
    with bus.publisher(bus.keys.frames) as frames, bus.publisher(bus.keys.ground_truth) as truth:
        for index in range(6):
            frames.put(frame_message(index))
            truth.put(GroundTruth(stamp_ns=1, seq=index, frame_seq=index, target_box=None, visible_fraction=0.0))
            time.sleep(0.1)
    time.sleep(0.1)
    stopping.set()
    thread.join(5)
    assert result == [0]
    files = [rotated_path(path, n) for n in range(10) if rotated_path(path, n).exists()]
    assert len(files) >= 3
    seqs = []
    for file in files:
        reader = RecordingReader(file)
        seqs += [m.publish_time_ns for m in reader]
        assert reader.complete  # each rotated file is finished properly
    assert seqs == [frame_message(i).stamp_ns for i in range(6)]  # only the frame key, in order
