"""Recording files: an MCAP writer that survives SIGKILL, with rotation, and a tolerant reader.

Layout of a recording (one MCAP file, or several with rotation):
- channel topic = the bus key the message arrived on, message encoding ``msgpack``;
- schema name = the message's ``type`` (``shared.codec.peek_type``), schema encoding
  ``jsonschema`` with the pydantic model's JSON schema (empty name/schema for undecodable data);
- message data = the payload bytes exactly as published, log_time = receive time (ns, wall
  clock), publish_time = the message's ``stamp_ns``, sequence = receive order in the file.

Crash safety: chunks are small and the writer finishes the open chunk and flushes it to the OS
at least every ``flush_interval_s`` (``tick``), so a killed recorder leaves at most a torn last
chunk; ``RecordingReader`` scans record by record, verifies chunk CRCs, skips a damaged chunk
and stops at a torn tail, reporting each problem in ``damage`` after the readable messages.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import BinaryIO, Literal

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap.writer import CompressionType, Writer
from pydantic import BaseModel, ConfigDict, Field

from shared.codec import CODEC_VERSION, MESSAGE_TYPES

MAGIC = b"\x89MCAP0\r\n"
MESSAGE_ENCODING = f"humanfollow-codec-{CODEC_VERSION}"
"""Payloads are the bus's own envelope (shared.codec: a msgpack header, then array segments)."""
SCHEMA_ENCODING = "jsonschema"
PROFILE = "humanfollow"
_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


class WriterSettings(BaseModel):
    """How recordings are written."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    path: Path = Field(description="first output file; rotated files get -0001, -0002 ... suffixes",
                       json_schema_extra={"cli_name": "out"})
    chunk_size: int = Field(default=256 * 1024, gt=0, description="bytes buffered per MCAP chunk before it is written")
    flush_interval_s: float = Field(default=0.05, gt=0, description="max age of unflushed data (lost on SIGKILL)")
    compression: Literal["none", "zstd", "lz4"] = Field(default="none", description="chunk compression")
    max_bytes: int = Field(default=0, ge=0, description="start a new file after this many bytes (0 = never)")
    max_duration_s: float = Field(default=0.0, ge=0, description="start a new file after this long (0 = never)")


@dataclass(frozen=True)
class RecordedMessage:
    key: str
    payload: bytes
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int


def rotated_path(first: Path, number: int) -> Path:
    """File ``number`` of a rotated recording (0 is the path given)."""
    return first if number == 0 else first.with_name(f"{first.stem}-{number:04d}{first.suffix}")


class RecordingWriter:
    """Append messages to MCAP file(s); call ``tick`` regularly; ``close`` finishes the file."""

    def __init__(self, settings: WriterSettings) -> None:
        self.settings = settings
        self.files: list[Path] = []
        self.messages_written = 0
        self._models = MESSAGE_TYPES
        self._stream: BinaryIO | None = None
        self._open(0)

    def _open(self, number: int) -> None:
        path = rotated_path(self.settings.path, number)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(path, "wb")  # noqa: SIM115 - kept open across calls, closed in _finish
        self._writer = Writer(self._stream, chunk_size=self.settings.chunk_size,
                              compression=_COMPRESSION[self.settings.compression])
        self._writer.start(profile=PROFILE, library="humanfollow recorder")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._sequence = 0
        self._opened_at = time.monotonic()
        self._dirty = False
        self._last_flush = time.monotonic()
        self.files.append(path)
        self._stream.flush()

    def _channel(self, key: str, schema_name: str) -> int:
        channel = self._channels.get((key, schema_name))
        if channel is not None:
            return channel
        if schema_name not in self._schemas:
            model = self._models.get(schema_name)
            if model is None:
                self._schemas[schema_name] = 0
            else:
                data = json.dumps(model.model_json_schema()).encode()
                self._schemas[schema_name] = self._writer.register_schema(schema_name, SCHEMA_ENCODING, data)
        channel = self._writer.register_channel(key, MESSAGE_ENCODING, self._schemas[schema_name])
        self._channels[(key, schema_name)] = channel
        return channel

    def write(self, key: str, payload: bytes, schema_name: str, log_time_ns: int, publish_time_ns: int) -> None:
        """Add one message (``schema_name`` "" when the payload could not be typed)."""
        self._rotate_if_due()
        channel = self._channel(key, schema_name)
        self._writer.add_message(channel, log_time_ns, bytes(payload), publish_time_ns, self._sequence)
        self._sequence += 1
        self.messages_written += 1
        self._dirty = True
        self.tick()

    def tick(self) -> None:
        """Flush the open chunk to the OS when it is older than ``flush_interval_s``."""
        now = time.monotonic()
        if self._dirty and now - self._last_flush >= self.settings.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        self._writer.flush()
        self._dirty = False
        self._last_flush = time.monotonic()

    def _rotate_if_due(self) -> None:
        assert self._stream is not None
        too_big = self.settings.max_bytes and self._stream.tell() >= self.settings.max_bytes
        too_old = self.settings.max_duration_s and time.monotonic() - self._opened_at >= self.settings.max_duration_s
        if self._sequence and (too_big or too_old):
            self._finish()
            self._open(len(self.files))

    def _finish(self) -> None:
        if self._stream is not None:
            self._writer.finish()
            self._stream.close()
            self._stream = None

    def close(self) -> None:
        self._finish()


@dataclass(frozen=True)
class Damage:
    path: Path
    offset: int
    messages_before: int
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: byte {self.offset} (after message {self.messages_before}): {self.reason}"


class RecordingReader:
    """Messages of one MCAP file in file (= receive) order, tolerant of torn and damaged chunks."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.damage: list[Damage] = []
        self.complete = False

    def __iter__(self) -> Iterator[RecordedMessage]:
        self.damage, self.complete = [], False
        schemas_by_id: dict[int, str] = {0: ""}
        channels: dict[int, Channel] = {}
        count = 0
        with open(self.path, "rb") as stream:
            if stream.read(len(MAGIC)) != MAGIC:
                self._damaged(0, count, "not an MCAP file (bad magic)")
                return
            while True:
                offset = stream.tell()
                head = stream.read(9)
                if not head:
                    self._damaged(offset, count, "file ends without footer (recorder was stopped hard)")
                    return
                if len(head) < 9:
                    self._damaged(offset, count, "torn record header at end of file")
                    return
                opcode, length = struct.unpack("<BQ", head)
                body = stream.read(length)
                if len(body) < length:
                    self._damaged(offset, count, f"torn last record ({len(body)} of {length} bytes)")
                    return
                if opcode == Opcode.FOOTER:
                    self.complete = True
                    return
                try:
                    records = self._records(opcode, body)
                except (CRCValidationError, McapError, struct.error, ValueError, UnicodeDecodeError) as error:
                    self._damaged(offset, count, f"damaged record skipped: {type(error).__name__}: {error}")
                    continue
                for record in records:
                    if isinstance(record, Schema):
                        schemas_by_id[record.id] = record.name
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels.get(record.channel_id)
                        if channel is None:
                            self._damaged(offset, count, f"message on unknown channel {record.channel_id}")
                            continue
                        yield RecordedMessage(channel.topic, record.data, schemas_by_id.get(channel.schema_id, ""),
                                              record.log_time, record.publish_time, record.sequence)
                        count += 1

    @staticmethod
    def _records(opcode: int, body: bytes) -> list:
        data = ReadDataStream(BytesIO(body))
        if opcode == Opcode.CHUNK:
            return breakup_chunk(Chunk.read(data), validate_crc=True)
        if opcode == Opcode.SCHEMA:
            return [Schema.read(data)]
        if opcode == Opcode.CHANNEL:
            return [Channel.read(data)]
        if opcode == Opcode.MESSAGE:
            return [Message.read(data, len(body))]
        return []

    def _damaged(self, offset: int, count: int, reason: str) -> None:
        self.damage.append(Damage(self.path, offset, count, reason))
