"""What a recording holds, read before anything is sent: its channels, its frame count, its target.

The summary section of a finished file answers at once; a torn file (no summary) is scanned.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from shared.codec import MESSAGE_TYPES, DecodeError
from shared.recording.mcapfile import RecordingReader
from shared.recording.mcapread import RAW_ENCODING
from shared.schemas import TargetInit

FRAME_TYPE = "rgbd_frame"


@dataclass(frozen=True)
class Channels:
    """What a recording holds: replayable bus keys (key -> message type) and foreign channels."""

    replayable: dict[str, str]
    foreign: list[str]


def _kind(encoding: str, schema_name: str, schema_encoding: str) -> str:
    """"bus" (a recorded bus message), "view" (a Foxglove image or derived channel) or "foreign"."""
    if encoding == RAW_ENCODING:
        return "bus"
    if encoding == "json" and schema_name in MESSAGE_TYPES and schema_encoding == "jsonschema":
        return "bus"
    if encoding == "protobuf" and schema_name.startswith("foxglove.") and schema_encoding == "protobuf":
        return "view"
    return "foreign"


def _summary_channels(path: Path) -> list[tuple[str, str, str, str]] | None:
    """(topic, encoding, schema name, schema encoding) of a finished file's channels; None if torn."""
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, struct.error, ValueError, OSError):
        return None
    if summary is None:
        return None
    schemas = summary.schemas
    return [(c.topic, c.message_encoding, getattr(schemas.get(c.schema_id), "name", ""),
             getattr(schemas.get(c.schema_id), "encoding", "")) for c in summary.channels.values()]


def scan_channels(files: tuple[Path, ...]) -> Channels:
    """Every recorded channel (summary, else a scan of the messages), sorted into bus and foreign."""
    replayable: dict[str, str] = {}
    foreign: list[str] = []
    for path in files:
        found = _summary_channels(path)
        if found is None:
            reader = RecordingReader(path)
            found = []
            for message in reader:
                found.append((message.key, RAW_ENCODING, message.schema_name, "jsonschema"))
            found += [(topic, "?", "", "") for topic in sorted(reader.foreign)]
        for topic, encoding, schema_name, schema_encoding in found:
            kind = _kind(encoding, schema_name, schema_encoding)
            if kind == "foreign":
                foreign.append(f"{path}: {topic} ({encoding or 'no encoding'}, schema {schema_name or 'none'!r})")
            elif kind == "bus":
                replayable.setdefault(topic, schema_name)
    return Channels(replayable, foreign)


@dataclass
class RecordedTarget:
    """The recording's first TargetInit: sent just before the frame it names."""

    frame_seq: int
    source: str
    payload: bytes
    log_time_ns: int
    sent: bool = field(default=False)


def first_target_init(files: tuple[Path, ...], key: str) -> RecordedTarget | None:
    """The first decodable ``TargetInit`` recorded on ``key`` (reading stops there)."""
    for path in files:
        for message in RecordingReader(path):
            if message.key != key:
                continue
            try:
                init = message.decode(TargetInit)
                return RecordedTarget(init.frame_seq, init.source, message.payload, message.log_time_ns)
            except DecodeError:
                continue
    return None


def frame_total(files: tuple[Path, ...]) -> int | None:
    """Frames in the recording from the files' summary statistics; None when a file has none (torn)."""
    total = 0
    for path in files:
        try:
            with open(path, "rb") as stream:
                summary = make_reader(stream).get_summary()
        except (McapError, struct.error, ValueError, OSError):
            return None
        if summary is None or summary.statistics is None:
            return None
        counts = summary.statistics.channel_message_counts
        for channel_id, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            if schema is not None and schema.name == FRAME_TYPE:  # a frame's one JSON or raw record
                total += counts.get(channel_id, 0)
    return total
