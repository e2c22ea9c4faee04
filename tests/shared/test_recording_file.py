"""Recording files: byte-exact round trip, rotation, torn and damaged files."""

from __future__ import annotations

import json
import struct

import pytest

from shared.codec import encode
from shared.keys import Keys
from shared.recording.mcapfile import RecordingReader, RecordingWriter, WriterSettings, rotated_path
from shared.recording.peek import peek_int
from shared.schemas import Health
from tests.services.camera.fixtures import frame_message, make_recording

KEYS = Keys("robot1")


def test_round_trip_is_byte_exact_and_ordered(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    writer = RecordingWriter(WriterSettings(codec="raw", path=path))
    sent = []
    for index in range(6):
        frame = encode(frame_message(index))
        health = encode(Health(stamp_ns=7 + index, seq=index, service="x", state="running",
                               frames_in=0, frames_out=0, dropped=0, rejected=0))
        for key, payload, kind in ((KEYS.frames.key, frame, "rgbd_frame"), (KEYS.health("x").key, health, "health")):
            writer.write(key, payload, kind, 100 + len(sent), peek_int(payload, "stamp_ns"))
            sent.append((key, payload, kind))
    writer.write(KEYS.tracks.key, b"\xc1garbage", "", 100 + len(sent), 0)  # undecodable payloads are kept too
    sent.append((KEYS.tracks.key, b"\xc1garbage", ""))
    writer.close()
    reader = RecordingReader(path)
    got = list(reader)
    assert reader.complete and not reader.damage
    assert [(m.key, m.payload, m.schema_name) for m in got] == sent
    assert [m.log_time_ns for m in got] == list(range(100, 100 + len(sent)))
    assert got[0].publish_time_ns == frame_message(0).stamp_ns
    assert [m.sequence for m in got] == list(range(len(sent)))


def test_schema_records_carry_the_json_schema(tmp_path) -> None:
    from mcap.reader import make_reader

    make_recording(tmp_path / "rec.mcap", 2, KEYS.frames.key)
    with open(tmp_path / "rec.mcap", "rb") as stream:
        reader = make_reader(stream)  # the standard reader accepts our files
        summary = reader.get_summary()
        schema = next(iter(summary.schemas.values()))
        channel = next(iter(summary.channels.values()))
        messages = list(reader.iter_messages())
    assert schema.name == "rgbd_frame" and schema.encoding == "jsonschema"
    assert "intrinsics" in json.loads(schema.data)["properties"]
    assert channel.topic == KEYS.frames.key and channel.message_encoding == "humanfollow-codec-2"
    assert len(messages) == 2


def test_rotation_by_size(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 9, KEYS.frames.key, max_bytes=40_000, chunk_size=4096)  # ~15 kB per frame
    files = list(tmp_path.glob("rec*.mcap"))
    assert path in files and rotated_path(path, 1) in files and len(files) >= 2
    got = [m.payload for f in [path] + [rotated_path(path, n) for n in range(1, len(files))]
           for m in RecordingReader(f)]
    assert got == payloads


@pytest.mark.parametrize("cut, survivors", [(1, 7), (5000, 7), (20_000, 6), (40_000, 5)])
def test_truncated_file_yields_complete_prefix_and_reports_it(tmp_path, cut, survivors) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 8, KEYS.frames.key, chunk_size=4096)  # one chunk per ~15 kB frame
    data = path.read_bytes()
    end_of_last = data.rindex(payloads[-1]) + len(payloads[-1])
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: end_of_last - cut])  # as if killed while writing the last chunk(s)
    reader = RecordingReader(torn)
    got = [m.payload for m in reader]
    assert got == payloads[:survivors]
    assert not reader.complete and len(reader.damage) == 1
    assert "torn.mcap" in str(reader.damage[0]) and "torn last record" in reader.damage[0].reason


def test_file_cut_between_chunks_is_reported_as_unfinished(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    writer = RecordingWriter(WriterSettings(codec="raw", path=path))
    first = encode(frame_message(0))
    writer.write(KEYS.frames.key, first, "rgbd_frame", 1, 1)
    writer.flush()
    flushed = path.stat().st_size  # what a SIGKILL right now would leave on disk
    writer.write(KEYS.frames.key, encode(frame_message(1)), "rgbd_frame", 2, 2)
    writer.close()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:flushed])
    reader = RecordingReader(cut)
    assert [m.payload for m in reader] == [first]
    assert len(reader.damage) == 1 and "without footer" in reader.damage[0].reason


def test_chunk_with_a_bad_crc_is_read_record_by_record_and_reported(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 5, KEYS.frames.key, chunk_size=4096)
    data = bytearray(path.read_bytes())
    third = data.find(payloads[2])
    data[third + 500] ^= 0xFF  # flip a byte inside frame 2's pixels: its chunk's CRC no longer matches
    path.write_bytes(bytes(data))
    reader = RecordingReader(path)
    got = [m.payload for m in reader]
    assert got[:2] + got[3:] == payloads[:2] + payloads[3:]
    damaged = bytearray(payloads[2])
    damaged[500] ^= 0xFF
    assert got[2] == bytes(damaged)  # kept, with the damage in it, and reported
    assert len(reader.damage) == 1 and "CRC" in reader.damage[0].reason and reader.damage[0].messages_before == 2


def test_chunk_with_a_broken_record_keeps_the_records_before_it(tmp_path) -> None:
    path = tmp_path / "rec.mcap"
    payloads = make_recording(path, 5, KEYS.frames.key, chunk_size=4096)
    data = bytearray(path.read_bytes())
    third = data.find(payloads[2])
    length_at = third - (2 + 4 + 8 + 8) - 8  # the message record: opcode, length, channel, seq, times, data
    data[length_at:length_at + 8] = b"\xff" * 8  # its length now runs past the chunk
    path.write_bytes(bytes(data))
    reader = RecordingReader(path)
    got = [m.payload for m in reader]
    assert got == payloads[:2] + payloads[3:]
    assert len(reader.damage) == 1 and "unreadable" in reader.damage[0].reason


def test_not_an_mcap_file(tmp_path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(struct.pack("<Q", 12345) * 4)
    reader = RecordingReader(path)
    assert list(reader) == [] and "bad magic" in reader.damage[0].reason
