"""Damaged and foreign files: what is still read, what is refused, and said so."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.writer import Writer

from lab.recorder.damage import decodable_messages, survival
from services.recorder.service import RecorderSettings, run_recorder
from services.replay.service import ReplaySettings, run_replay
from services.sim.render_file import render_messages
from services.sim.simulation import SimSettings
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordingReader, RecordingWriter, WriterSettings
from shared.runtime import Counters
from shared.schemas import Box, GroundTruth, Health, TargetPose, TargetTrack, VelocityCommand
from tests.procs import ROOT

FLIPS = 200


SERVICES = ("sim", "tracker", "reid", "motion", "pose", "recorder", "monitor")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    """A whole scenario (16 s, 480 frames) in the Foxglove layout with the message mix of a demo
    recording (measured on ./run demo's short_disappearance: per frame a track, a target pose and
    ~3.4 commands; each service's health at 1 Hz), the tracks taken from the ground truth."""
    path = tmp_path_factory.mktemp("damage") / "turn.mcap"
    keys = MemoryBus().keys
    writer = RecordingWriter(WriterSettings(path=path, flush_interval_s=1e9))
    commands = 0
    for topic, message in render_messages("turn_and_fast", 1, SimSettings(), keys):
        writer.write_message(topic.key, message, message.stamp_ns)
        if not isinstance(message, GroundTruth):
            continue
        stamp, seq = message.stamp_ns, message.frame_seq
        box = message.target_box or Box(x=300, y=200, w=40, h=80)
        writer.write_message(keys.tracks.key, TargetTrack(
            stamp_ns=stamp, seq=seq, frame_seq=seq, track_id=1, box=box, center=box.center, depth_m=2.5,
            psr=12.5 + seq % 5, psr_aver=11.0, pl=0, learned=True, latency_ms=20.0), stamp)
        writer.write_message(keys.target_pose.key, TargetPose(
            stamp_ns=stamp, seq=seq, frame_seq=seq, robot_x=2.5, robot_y=0.1, map_x=seq * 0.01, map_y=0.5, pl=0), stamp)
        while commands < seq * 3.4:
            writer.write_message(keys.cmd_vel.key, VelocityCommand(stamp_ns=stamp, seq=commands, linear=0.4,
                                                                   angular=0.05, reason="following"), stamp)
            commands += 1
        if seq % 30 == 0:
            for name in SERVICES:
                writer.write_message(keys.health(name).key, Health(
                    stamp_ns=stamp, seq=seq // 30, service=name, state="running", frames_in=seq, frames_out=seq,
                    dropped=0, rejected=0), stamp)
    writer.close()
    return path


@pytest.mark.parametrize("seed", [1, 2])
def test_two_hundred_flipped_bytes_keep_99_percent_of_the_messages(rendered, seed) -> None:
    """A flip inside zstd's literals changes one depth pixel: the frame is kept and the chunk's CRC
    mismatch reported; a flip that breaks a chunk loses what it held: a depth image has a chunk of
    its own, so its frame is read without depth (counted and reported); the summary's channels keep
    every later message readable."""
    intact = _intact(rendered)
    result = survival(rendered, FLIPS, seed, intact)
    assert result.problems, "the damage went unreported"
    assert result.share >= 0.99, f"{result.kept} of {result.intact} messages read ({result.share:.1%})"
    assert result.share_without_frames >= 0.99, result
    assert 0 < result.depth_lost <= result.kept_frames, result


_INTACT: dict[Path, tuple[int, int]] = {}


def _intact(path: Path) -> tuple[int, int]:
    if path not in _INTACT:
        reader = RecordingReader(path)
        messages = [m.schema_name for m in reader]
        assert reader.complete and not reader.damage
        _INTACT[path] = (len(messages), messages.count("rgbd_frame"))
    return _INTACT[path]


def test_channels_defined_in_a_destroyed_chunk_come_from_the_summary(rendered, tmp_path) -> None:
    data = bytearray(rendered.read_bytes())
    first_chunk = data.index(b"\x06", 8 + 9 + 30)  # after the magic and the header: the first chunk record
    for offset in range(first_chunk + 9, first_chunk + 9 + 2000):
        data[offset] ^= 0xFF  # the chunk that defines the channels is beyond repair
    damaged = tmp_path / "first-chunk.mcap"
    damaged.write_bytes(bytes(data))
    intact = _intact(rendered)[0]
    kept, problems = decodable_messages(damaged)
    assert problems and kept >= 0.99 * intact, (kept, intact)


@pytest.mark.parametrize("opcode", [0x06, 0x07], ids=["chunk", "message-index"])
def test_a_damaged_record_length_swallows_nothing_after_it(rendered, tmp_path, opcode) -> None:
    """A flipped high byte in a record's length, still inside the file, would make the reader skip
    every record it covers; the record's own fields say where it ends."""
    data = bytearray(rendered.read_bytes())
    offset, seen = 8, 0
    while True:  # walk the records to the 50th of this kind
        kind, length = data[offset], int.from_bytes(data[offset + 1:offset + 9], "little")
        seen += kind == opcode
        if seen == 50:
            break
        offset += 9 + length
    data[offset + 3] ^= 0x01   # +65536 bytes
    damaged = tmp_path / "length.mcap"
    damaged.write_bytes(bytes(data))
    reader = RecordingReader(damaged)
    kept = sum(1 for _ in reader)
    assert kept == _intact(rendered)[0], reader.damage
    assert any("fields end" in problem.reason for problem in reader.damage), reader.damage


def _foreign(path: Path) -> Path:
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="someone else")
        schema = writer.register_schema("geometry_msgs/msg/Twist", "ros2msg", b"float64 x")
        channel = writer.register_channel("humanfollow/robot1/motion/cmd_vel", "cdr", schema)
        writer.add_message(channel, 1, b"\x00\x01\x00\x00" + b"\x00" * 48, 1)
        writer.finish()
    return path


def test_replay_refuses_a_foreign_encoding(tmp_path) -> None:
    bus = MemoryBus()
    seen: list[str] = []
    with bus.subscribe_raw(bus.keys.everything, lambda key, payload, kind: seen.append(key)):
        code = run_replay(bus, ReplaySettings(files=(_foreign(tmp_path / "ros.mcap"),), wait_subscribers_s=0),
                          threading.Event(), Counters())
    assert code == 2 and seen == []


def test_replay_refuses_a_foreign_json_file(tmp_path) -> None:
    path = tmp_path / "json.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("my.Twist", "jsonschema", b"{}")
        channel = writer.register_channel("humanfollow/robot1/motion/cmd_vel", "json", schema)
        writer.add_message(channel, 1, json.dumps({"linear": 9}).encode(), 1)
        writer.finish()
    assert run_replay(MemoryBus(), ReplaySettings(files=(path,), wait_subscribers_s=0), threading.Event(),
                      Counters()) == 2


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all\n" * 10, None])
def test_report_exits_non_zero_with_a_reason_on_a_file_it_cannot_use(tmp_path, content) -> None:
    path = tmp_path / "bad.mcap"
    if content is None:
        _foreign(path)
    else:
        path.write_bytes(content)
    result = subprocess.run([sys.executable, "-m", "lab.report", str(path), "--out", str(tmp_path / "out")],
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    reason = {b"": "is empty", None: "foreign channels"}.get(content, "not an MCAP file")
    assert reason in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()


def test_overlapping_key_filters_record_each_message_once(tmp_path) -> None:
    bus = MemoryBus()
    path = tmp_path / "rec.mcap"
    keys = bus.keys
    exprs = (keys.everything, keys.tracks.key, f"humanfollow/{keys.robot_id}/tracker/*", keys.everything)
    settings = RecorderSettings(writer=WriterSettings(path=path), key_exprs=exprs)
    stopping = threading.Event()
    thread = threading.Thread(target=run_recorder, args=(bus, settings, stopping, Counters()))
    thread.start()
    time.sleep(0.2)
    with bus.publisher(keys.tracks) as publisher:
        for seq in range(5):
            publisher.put(TargetTrack(stamp_ns=seq, seq=seq, frame_seq=seq, track_id=0, box=Box(x=1, y=1, w=5, h=5),
                                      center=(3.5, 3.5), depth_m=1.0, psr=9.0, psr_aver=9.0, pl=0, learned=True,
                                      latency_ms=1.0))
    time.sleep(0.2)
    stopping.set()
    thread.join(10)
    assert [m.decode().seq for m in RecordingReader(path)] == [0, 1, 2, 3, 4]
