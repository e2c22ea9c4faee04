"""Recording files: MCAP writers that survive SIGKILL, with rotation (the reader is ``mcapread``).

Two layouts (``WriterSettings.codec``):

- ``foxglove`` (default): the well-known schemas, so Foxglove, rerun and any MCAP tool show a
  recording (``shared.recording.foxglove_codec``: JSON messages with their JSON schema, JPEG or
  raw colour, lossless 16UC1 depth (or 16-bit PNG), camera calibration; ``foxglove_view``: box
  annotations, poses, transforms, routes). Written with foxglove-sdk's MCAP writer, zstd chunks
  (level 3, zstd's default: the recorder compresses live beside the tracker); each message (at
  least each depth image) gets a chunk of its own, so damage to a chunk loses that message only
  (for a depth image the reader passes its frame on without depth). Why 16UC1 and not PNG: a
  flipped byte inside a PNG fails its CRC and loses the image, and PNG costs more CPU
  (docs/recordings.md). Every message reads back exactly,
  except colour when it is JPEG.
- ``raw``: channel topic = the bus key, message encoding ``humanfollow-codec-N``, data = the
  payload bytes exactly as published (byte-exact replays and tests).

Both: log_time = receive time (ns), the message's ``stamp_ns`` as the capture stamp. Crash
safety: the writer finishes the open chunk and flushes it to the OS at least every
``flush_interval_s`` (``tick``), so a killed recorder leaves at most a torn last chunk.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import BinaryIO, Literal, Protocol

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.writer import CompressionType, Writer
from pydantic import BaseModel, ConfigDict, Field

from shared.codec import MESSAGE_TYPES, DecodeError, decode
from shared.recording import foxglove_codec as fx
from shared.recording.foxglove_view import FoxgloveView
from shared.recording.mcapread import MAGIC, RAW_ENCODING, Damage, RecordedMessage, RecordingReader
from shared.schemas import Message, message_type

__all__ = ["MAGIC", "MESSAGE_ENCODING", "Damage", "RecordedMessage", "RecordingReader", "RecordingWriter",
           "WriterSettings", "rotated_path"]
log = logging.getLogger("humanfollow.recorder")

MESSAGE_ENCODING = RAW_ENCODING
SCHEMA_ENCODING = "jsonschema"
PROFILE = "humanfollow"
_RAW_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
_FOXGLOVE_COMPRESSION = {"none": None, "zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4}


class WriterSettings(BaseModel):
    """How recordings are written."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    path: Path = Field(description="first output file; rotated files get -0001, -0002 ... suffixes",
                       json_schema_extra={"cli_name": "out"})
    codec: Literal["foxglove", "raw"] = Field(
        default="foxglove", description="foxglove: well-known schemas (JPEG colour); raw: the bus bytes, byte-exact")
    color: fx.ColorFormat = Field(default="jpeg", description="foxglove codec: colour as JPEG or lossless rgb8")
    jpeg_quality: int = Field(default=75, ge=1, le=100, description="foxglove codec: JPEG quality of colour frames")
    depth: fx.DepthFormat = Field(
        default="16UC1", description="foxglove codec: depth as 16UC1 (zstd chunks) or 16-bit PNG, both lossless")
    view_channels: bool = Field(
        default=True, description="foxglove codec: also write box annotations, poses, transforms and routes")
    chunk_per_message: bool = Field(
        default=True,
        description="foxglove codec: every message in an MCAP chunk of its own, so damage loses one message; "
                    "on a demo recording 3 % larger, and 200 flipped bytes keep 99.9 % of the messages "
                    "instead of 98.9-99.9 % (depth images always get a chunk of their own)")
    chunk_size: int = Field(default=256 * 1024, gt=0, description="bytes buffered per MCAP chunk before it is written")
    flush_interval_s: float = Field(default=0.05, gt=0, description="max age of unflushed data (lost on SIGKILL)")
    compression: Literal["auto", "none", "zstd", "lz4"] = Field(
        default="auto", description="chunk compression (auto: zstd for foxglove, none for raw)")
    compression_level: int = Field(default=3, ge=0, le=19,
                                   description="foxglove codec: zstd level of the chunks (0 = zstd's default, 3)")
    max_bytes: int = Field(default=0, ge=0, description="start a new file after this many bytes (0 = never)")
    max_duration_s: float = Field(default=0.0, ge=0, description="start a new file after this long (0 = never)")


def rotated_path(first: Path, number: int) -> Path:
    """File ``number`` of a rotated recording (0 is the path given)."""
    return first if number == 0 else first.with_name(f"{first.stem}-{number:04d}{first.suffix}")


class _File(Protocol):
    def open(self, path: Path) -> None: ...
    def write(self, key: str, payload: bytes, schema_name: str, log_time_ns: int, publish_time_ns: int) -> bool: ...
    def flush(self) -> None: ...
    def size(self) -> int: ...
    def close(self) -> None: ...


class _RawFile:
    """The bus payloads as published (``humanfollow-codec-N``), written with the mcap library."""

    def __init__(self, settings: WriterSettings) -> None:
        self.settings = settings
        self._stream: BinaryIO | None = None

    def open(self, path: Path) -> None:
        compression = "none" if self.settings.compression == "auto" else self.settings.compression
        self._stream = open(path, "wb")  # noqa: SIM115 - kept open across calls, closed in close()
        self._writer = Writer(self._stream, chunk_size=self.settings.chunk_size,
                              compression=_RAW_COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library="humanfollow recorder")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._sequence = 0
        self._stream.flush()

    def _channel(self, key: str, schema_name: str) -> int:
        channel = self._channels.get((key, schema_name))
        if channel is not None:
            return channel
        if schema_name not in self._schemas:
            model = MESSAGE_TYPES.get(schema_name)
            if model is None:
                self._schemas[schema_name] = 0
            else:
                data = json.dumps(model.model_json_schema()).encode()
                self._schemas[schema_name] = self._writer.register_schema(schema_name, SCHEMA_ENCODING, data)
        channel = self._writer.register_channel(key, MESSAGE_ENCODING, self._schemas[schema_name])
        self._channels[(key, schema_name)] = channel
        return channel

    def write(self, key: str, payload: bytes, schema_name: str, log_time_ns: int, publish_time_ns: int) -> bool:
        self._writer.add_message(self._channel(key, schema_name), log_time_ns, bytes(payload), publish_time_ns,
                                 self._sequence)
        self._sequence += 1
        return True

    def flush(self) -> None:
        self._writer.flush()

    def size(self) -> int:
        assert self._stream is not None
        return self._stream.tell()

    def close(self) -> None:
        if self._stream is not None:
            self._writer.finish()
            self._stream.close()
            self._stream = None


class _FoxgloveFile:
    """Messages in Foxglove's schemas, written with foxglove-sdk's MCAP writer."""

    def __init__(self, settings: WriterSettings) -> None:
        self.settings = settings
        self._writer: foxglove.mcap.MCAPWriter | None = None
        self.rejected = 0

    def open(self, path: Path) -> None:
        self._path = path
        self._context = foxglove.Context()
        compression = "zstd" if self.settings.compression == "auto" else self.settings.compression
        options = MCAPWriteOptions(compression=_FOXGLOVE_COMPRESSION[compression], profile=PROFILE,
                                   chunk_size=self.settings.chunk_size, compression_threads=0,
                                   compression_level=self.settings.compression_level)
        self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._context, writer_options=options)
        self._channels: dict[tuple[str, str], foxglove.Channel] = {}
        self._view = FoxgloveView()

    def write(self, key: str, payload: bytes, schema_name: str, log_time_ns: int, publish_time_ns: int) -> bool:
        try:
            message = decode(payload)
        except DecodeError as error:
            self.rejected += 1
            if self.rejected in (1, 10, 100) or self.rejected % 1000 == 0:
                log.warning("recorder: %d undecodable payloads not recorded (last on %s: %s)",
                            self.rejected, key, error)
            return False
        self.write_message(key, message, log_time_ns)
        return True

    def write_message(self, key: str, message: Message, log_time_ns: int) -> None:
        items = fx.message_items(key, message, log_time_ns, self.settings.color, self.settings.jpeg_quality,
                                 self.settings.depth)
        if self.settings.view_channels:
            items += self._view.items(key, message, log_time_ns)
        for item in items:
            isolate = self.settings.chunk_per_message or item.topic.endswith("/" + fx.DEPTH)
            if isolate:
                self.flush()  # a depth image in a chunk of its own: damage to it loses that frame only
            self._log(item)
            if isolate:
                self.flush()

    def _log(self, item: fx.Item) -> None:
        channel = self._channels.get((item.topic, item.schema_name))
        if channel is None:
            channel = self._channels[(item.topic, item.schema_name)] = fx.channel_for(item, self._context)
        channel.log(item.message if item.is_json else item.message.encode(), log_time=item.log_time_ns)

    def flush(self) -> None:
        if self._writer is not None:
            self._writer.flush()

    def size(self) -> int:
        return os.path.getsize(self._path)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            for channel in self._channels.values():
                channel.close()
            self._writer = None


class RecordingWriter:
    """Append messages to MCAP file(s); call ``tick`` regularly; ``close`` finishes the file."""

    def __init__(self, settings: WriterSettings) -> None:
        self.settings = settings
        self.files: list[Path] = []
        self.messages_written = 0
        self._file: _File = _FoxgloveFile(settings) if settings.codec == "foxglove" else _RawFile(settings)
        self._open(0)

    @property
    def rejected(self) -> int:
        """payloads the foxglove codec could not decode (not recorded, logged)"""
        return getattr(self._file, "rejected", 0)

    def _open(self, number: int) -> None:
        path = rotated_path(self.settings.path, number)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file.open(path)
        self._sequence = 0
        self._opened_at = time.monotonic()
        self._dirty = False
        self._last_flush = time.monotonic()
        self.files.append(path)

    def write(self, key: str, payload: bytes, schema_name: str, log_time_ns: int, publish_time_ns: int) -> None:
        """Add one message (``schema_name`` "" when the payload could not be typed)."""
        self._rotate_if_due()
        if self._file.write(key, payload, schema_name, log_time_ns, publish_time_ns):
            self._sequence += 1
            self.messages_written += 1
            self._dirty = True
        self.tick()

    def write_message(self, key: str, message: Message, log_time_ns: int) -> None:
        """Add one typed message (no decode for the foxglove codec)."""
        if isinstance(self._file, _FoxgloveFile):
            self._rotate_if_due()
            self._file.write_message(key, message, log_time_ns)
            self._sequence += 1
            self.messages_written += 1
            self._dirty = True
            self.tick()
        else:
            from shared.codec import encode

            self.write(key, encode(message), message_type(message), log_time_ns, message.stamp_ns)

    def tick(self) -> None:
        """Flush the open chunk to the OS when it is older than ``flush_interval_s``."""
        now = time.monotonic()
        if self._dirty and now - self._last_flush >= self.settings.flush_interval_s:
            self.flush()

    def flush(self) -> None:
        self._file.flush()
        self._dirty = False
        self._last_flush = time.monotonic()

    def _rotate_if_due(self) -> None:
        too_big = self.settings.max_bytes and self._file.size() >= self.settings.max_bytes
        too_old = self.settings.max_duration_s and time.monotonic() - self._opened_at >= self.settings.max_duration_s
        if self._sequence and (too_big or too_old):
            self._file.close()
            self._open(len(self.files))

    def close(self) -> None:
        self._file.close()
