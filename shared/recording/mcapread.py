"""Reading recordings back into the project's messages, tolerant of torn and damaged files.

Two layouts are read: the Foxglove one (``shared.recording.foxglove_codec``: JSON messages and
Foxglove images, a frame rebuilt from its parts) and the raw one (message encoding
``humanfollow-codec-N``: the bus payload bytes as published). Channels of any other encoding
are foreign: they are skipped and reported in ``damage`` (``foreign`` lists their topics).

Damage: the reader scans record by record. The schema and channel records of the summary
section (after the data, repeated by the writer) are read first, so a damaged chunk that first
defined a channel does not orphan that channel's later messages. A chunk whose CRC does not
match is still opened and its records parsed; messages that parse and decode are kept (their
content may carry the damaged bytes: the problem is reported in ``damage``), and the scan stops
at a torn tail. Nothing is dropped silently: every skipped record or message is in ``damage``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import get_chunk_data_stream
from mcap_protobuf.decoder import DecoderFactory

from shared.codec import CODEC_VERSION, MESSAGE_TYPES, DecodeError, decode
from shared.codec import encode as encode_payload
from shared.recording import foxglove_codec as fx
from shared.schemas import Message as BusMessage

MAGIC = b"\x89MCAP0\r\n"
RAW_ENCODING = f"humanfollow-codec-{CODEC_VERSION}"
"""Raw layout: payloads are the bus's own envelope (shared.codec: a msgpack header, then arrays)."""
_FOOTER_SIZE = 1 + 8 + 20
_PARSE_ERRORS = (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError, IndexError,
                 zlib.error, MemoryError, OverflowError)


@dataclass(frozen=True)
class RecordedMessage:
    """One bus message of a recording. ``payload`` is the bus encoding (built on demand for the
    Foxglove layout); ``decode()`` gives the message itself."""

    key: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    """the message's capture stamp (``stamp_ns``)"""
    sequence: int
    raw: bytes | None = None
    build: Callable[[], BusMessage] | None = field(default=None, compare=False, repr=False)

    @property
    def payload(self) -> bytes:
        return self.raw if self.raw is not None else encode_payload(self.decode())

    def decode(self, expected: type | None = None) -> Any:
        """The message (``DecodeError`` if it cannot be rebuilt or is not ``expected``)."""
        if self.raw is not None:
            return decode(self.raw, expected)
        assert self.build is not None
        message = self.build()
        if expected is not None and not isinstance(message, expected):
            raise DecodeError(f"expected {expected.__name__}, got {type(message).__name__}")
        return message


@dataclass(frozen=True)
class Damage:
    path: Path
    offset: int
    messages_before: int
    reason: str

    def __str__(self) -> str:
        return f"{self.path}: byte {self.offset} (after message {self.messages_before}): {self.reason}"


def fields_end(opcode: int, body: bytes) -> int:
    """Where a chunk's or message index's fields end inside its body (they say their own lengths;
    a damaged record length would otherwise swallow the records after it)."""
    if opcode == Opcode.MESSAGE_INDEX:
        return 6 + int(struct.unpack_from("<I", body, 2)[0])  # channel id (u16), entries' bytes (u32)
    data = ReadDataStream(BytesIO(body))
    Chunk.read(data)
    return int(data.count)


def _read_records(body: bytes, opcode: int, validate: bool) -> tuple[list[Any], str | None]:
    """Records of one top-level record; for a chunk also the reason it is damaged (or None)."""
    data = ReadDataStream(BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return [Schema.read(data)], None
    if opcode == Opcode.CHANNEL:
        return [Channel.read(data)], None
    if opcode == Opcode.MESSAGE:
        return [Message.read(data, len(body))], None
    if opcode != Opcode.CHUNK:
        return [], None
    chunk = Chunk.read(data)
    try:
        stream, length = get_chunk_data_stream(chunk, validate_crc=False)
    except Exception as error:  # noqa: BLE001 - zstandard and lz4 raise their own error types
        raise McapError(f"chunk cannot be decompressed ({chunk.compression}): {error}") from None
    problem = None
    if validate and chunk.uncompressed_crc:
        inner = stream.read(length)
        if zlib.crc32(inner) != chunk.uncompressed_crc:
            problem = "chunk CRC mismatch"
        stream, length = ReadDataStream(BytesIO(inner)), len(inner)
    records: list[Any] = []
    try:
        while stream.count < length:
            kind, size = stream.read1(), stream.read8()
            if size > length - stream.count:
                raise McapError(f"record of {size} bytes overruns the chunk")
            inner_body = stream.read(size)
            records.extend(_read_records(inner_body, kind, False)[0] if kind in (
                Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE) else [])
    except _PARSE_ERRORS as error:
        problem = f"{problem or 'damaged chunk'}; records after {len(records)} unreadable ({error})"
    return records, problem


class RecordingReader:
    """Messages of one MCAP file in file (= receive) order, tolerant of torn and damaged files."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.damage: list[Damage] = []
        self.foreign: set[str] = set()
        self.complete = False
        self.mcap_messages = 0
        """MCAP message records read (a frame is several)"""
        self.frames_depth_lost = 0
        """frames read without their depth image (it was in a damaged chunk)"""

    def __iter__(self) -> Iterator[RecordedMessage]:
        self.damage, self.foreign, self.complete, self.mcap_messages = [], set(), False, 0
        self._count = 0
        with open(self.path, "rb") as stream:
            if stream.read(len(MAGIC)) != MAGIC:
                self._damaged(0, "not an MCAP file (bad magic)")
                return
            self._schemas: dict[int, Schema] = {}
            self._channels: dict[int, Channel] = {}
            self._read_summary(stream)
            self._frames = fx.FrameAssembler()
            self._protobuf = DecoderFactory()
            yield from self._scan(stream)
            for key, parts in self._frames.finish():
                yield self._frame(key, parts)
        if self._frames.incomplete:
            self._damaged(-1, f"{self._frames.incomplete} frame(s) with a missing part were skipped")
        self.frames_depth_lost = self._frames.depth_lost
        if self._frames.depth_lost:
            self._damaged(-1, f"{self._frames.depth_lost} frame(s) read without their depth image "
                              "(it was in a damaged chunk)")

    def _read_summary(self, stream: Any) -> None:
        """Schemas and channels from the summary section, if the footer and summary are readable."""
        try:
            stream.seek(-(_FOOTER_SIZE + len(MAGIC)), 2)
            tail = stream.read(_FOOTER_SIZE + len(MAGIC))
            if tail[-len(MAGIC):] != MAGIC or tail[0] != Opcode.FOOTER:
                return
            footer = Footer.read(ReadDataStream(BytesIO(tail[9:_FOOTER_SIZE])))
            end = stream.seek(0, 2) - _FOOTER_SIZE - len(MAGIC)
            if not footer.summary_start or footer.summary_start >= end:
                return
            stream.seek(footer.summary_start)
            summary = stream.read(end - footer.summary_start)
        except (OSError, *_PARSE_ERRORS):
            return
        position = 0
        while position + 9 <= len(summary):
            opcode, length = struct.unpack_from("<BQ", summary, position)
            body = summary[position + 9:position + 9 + length]
            position += 9 + length
            if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL) or len(body) < length:
                continue
            try:
                self._define(_read_records(body, opcode, False)[0])
            except _PARSE_ERRORS:
                continue

    def _define(self, records: list[Any]) -> None:
        for record in records:
            if isinstance(record, Schema):
                self._schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channels[record.id] = record

    def _scan(self, stream: Any) -> Iterator[RecordedMessage]:
        size = stream.seek(0, 2)
        stream.seek(len(MAGIC))
        while True:
            offset = stream.tell()
            head = stream.read(9)
            if not head:
                self._damaged(offset, "file ends without footer (recorder was stopped hard)")
                return
            if len(head) < 9:
                self._damaged(offset, "torn record header at end of file")
                return
            opcode, length = struct.unpack("<BQ", head)
            if opcode == Opcode.FOOTER:
                self.complete = True
                return
            if length > size - offset - 9:
                if self._resync(stream, offset, size, f"torn last record ({size - offset - 9} of {length} bytes)"):
                    continue
                return
            body = stream.read(length)
            if opcode in (Opcode.CHUNK, Opcode.MESSAGE_INDEX):
                body = self._within_fields(stream, offset, opcode, body)
            try:
                records, problem = _read_records(body, opcode, True)
            except _PARSE_ERRORS as error:
                self._resync(stream, offset, size, f"damaged record skipped: {type(error).__name__}: {error}",
                             fallback=offset + 9 + length)
                continue
            if problem:
                kept = sum(isinstance(record, Message) for record in records)
                self._damaged(offset, f"{problem}: {kept} messages read from it, their content unchecked")
            for record in records:
                if isinstance(record, Message):
                    message = self._message(offset, record)
                    if message is not None:
                        yield message
                else:
                    self._define([record])

    def _within_fields(self, stream: Any, offset: int, opcode: int, body: bytes) -> bytes:
        """``body``, cut where its fields end when its record length says more (the length was
        damaged: it would swallow the records after it); reading then goes on there."""
        try:
            end = fields_end(opcode, body)
        except _PARSE_ERRORS:
            return body  # the record itself is damaged: reported when it is read
        if end >= len(body):
            return body
        self._damaged(offset, f"record length {len(body)} but its fields end at {end}: "
                              f"reading resumed at byte {offset + 9 + end}")
        stream.seek(offset + 9 + end)
        return body[:end]

    def _resync(self, stream: Any, offset: int, size: int, reason: str, fallback: int | None = None) -> bool:
        """After a record whose header cannot be trusted: go on at the next plausible chunk record
        (else at ``fallback``); False (reason reported as is) when there is none."""
        found = _next_chunk(stream, offset + 1, size)
        if found is None and fallback is None:
            self._damaged(offset, reason)
            return False
        resume = found if found is not None else fallback
        self._damaged(offset, f"{reason}; reading resumed at byte {resume}")
        stream.seek(resume)
        return True
    def _message(self, offset: int, record: Message) -> RecordedMessage | None:
        self.mcap_messages += 1
        channel = self._channels.get(record.channel_id)
        if channel is None:
            self._damaged(offset, f"message on unknown channel {record.channel_id}")
            return None
        schema = self._schemas.get(channel.schema_id)
        name = schema.name if schema is not None else ""
        if channel.message_encoding == RAW_ENCODING:
            return self._yield(channel.topic, name, record, record.publish_time, raw=record.data)
        if channel.message_encoding == "json" and name in MESSAGE_TYPES:
            if name == fx.FRAME_TYPE:
                depthless = self._frames.meta(channel.topic, record.data)
                return None if depthless is None else self._frame(*depthless)
            data = record.data
            return self._yield(channel.topic, name, record, _json_stamp(data),
                               build=lambda: fx.from_json(name, data))
        if channel.message_encoding == "protobuf" and schema is not None:
            key, _, part = channel.topic.rpartition("/")
            if part not in (fx.COLOR, fx.DEPTH) or not name.endswith(("CompressedImage", "RawImage")):
                return None  # a derived view channel (annotations, poses, routes): not a bus message
            try:
                image = self._protobuf.decoder_for("protobuf", schema)(record.data)  # type: ignore[misc]
            except Exception as error:  # noqa: BLE001 - protobuf's DecodeError is not exported stably
                self._damaged(offset, f"undecodable {name} on {channel.topic}: {error}")
                return None
            done = self._frames.part(key, part, image, (record.log_time, record.sequence))
            return None if done is None else self._frame(*done)
        if channel.topic not in self.foreign and channel.message_encoding not in ("json", "protobuf"):
            self.foreign.add(channel.topic)
            self._damaged(offset, f"foreign message encoding {channel.message_encoding!r} on {channel.topic}")
        return None

    def _frame(self, key: str, parts: dict[str, Any]) -> RecordedMessage:
        """An assembled frame, timed by its colour image's record."""
        log_time, sequence = parts["record"]
        self._count += 1
        return RecordedMessage(key, fx.FRAME_TYPE, log_time, int(parts["meta"].get("stamp_ns", 0)), sequence,
                               None, lambda: fx.build_frame(parts))

    def _yield(self, key: str, name: str, record: Message, stamp: int, raw: bytes | None = None,
               build: Callable[[], BusMessage] | None = None) -> RecordedMessage:
        self._count += 1
        return RecordedMessage(key, name, record.log_time, stamp, record.sequence, raw, build)

    def _damaged(self, offset: int, reason: str) -> None:
        self.damage.append(Damage(self.path, offset, getattr(self, "_count", 0), reason))


_TOP_LEVEL = {Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE,
              Opcode.DATA_END, Opcode.FOOTER, Opcode.ATTACHMENT, Opcode.METADATA}


def _next_chunk(stream: Any, start: int, size: int, window: int = 1 << 20) -> int | None:
    """Offset of the next chunk record whose length ends exactly where another record begins."""
    position = start
    while position < size - 9:
        stream.seek(position)
        data = stream.read(window + 9)
        index = data.find(bytes([Opcode.CHUNK]))
        while 0 <= index < min(window, len(data) - 9):
            length = struct.unpack_from("<Q", data, index + 1)[0]
            after = position + index + 9 + length
            if length >= 40 and after < size:
                stream.seek(after)
                if stream.read(1)[0] in _TOP_LEVEL:
                    return position + index
            index = data.find(bytes([Opcode.CHUNK]), index + 1)
        position += window
    return None


def _json_stamp(data: bytes) -> int:
    """``stamp_ns`` of a JSON message without decoding the rest (0 if not found)."""
    marker = data.find(b'"stamp_ns":')
    if marker < 0:
        return 0
    digits = data[marker + 11:marker + 31].split(b",", 1)[0].split(b"}", 1)[0]
    return int(digits) if digits.isdigit() else 0
