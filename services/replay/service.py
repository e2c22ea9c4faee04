"""The replay's bus adapter: recorded payloads back onto their recorded keys, bytes unchanged.

Before the first message it waits (up to ``wait_subscribers_s``) until every recorded frame key
(every recorded key if there are no frames) has a matching subscriber, so nothing is sent into
the void. In lockstep the recorded messages on the acknowledgement key (``keys.tracks``) are not
replayed: the live tracker produces them. Files of a rotated recording are played in the order
given. A torn or damaged file is replayed as far as it is readable, then reported (exit 1).

In lockstep the tracker is started from the recording's own first ``TargetInit`` (``keys.target_init``,
usually re-id's after enrolment): it is sent just before the frame it names, and its recorded copy
is not sent again; the frames before it wait only ``lockstep_startup_wait_s`` (a tracker without a
target answers nothing). A recording without a target: if the tracker answers nothing for a second,
the replay says so and how to give one (each frame still waits ``lockstep_timeout_s`` for it: a
tracker started from ground truth or a box may take that long to start).

Recordings of both layouts are replayed (``shared.recording.mcapread``): the raw one sends the
recorded bytes, the Foxglove one the messages rebuilt from it. A file with a channel of a foreign
encoding or schema (not written by the recorder) is refused before anything is sent (exit 2):
its topics could be this robot's keys, with payloads no service can trust.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from pydantic import BaseModel, ConfigDict, Field

from services.replay.player import Acks, Lockstep, OriginalTiming
from shared.bus import ZenohBus
from shared.codec import MESSAGE_TYPES, DecodeError
from shared.keys import Topic
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordedMessage, RecordingReader
from shared.recording.mcapread import RAW_ENCODING
from shared.recording.peek import peek_int
from shared.runtime import Counters
from shared.schemas import TargetInit, TargetTrack

log = logging.getLogger("humanfollow.replay")
FRAME_TYPE = "rgbd_frame"
NO_ANSWER_WARN_S = 1.0
HOW_TO_GIVE_A_TARGET = (
    "give the tracker one: let re-id enrol the person (her face in view), or, with the replay profile, "
    "--extra tracker=--init-from-groundtruth (a recording with camera/groundtruth) or "
    "--set tracker.init-box=X,Y,W,H, or the tracker/init queryable")


class ReplaySettings(BaseModel):
    """What to replay and how fast."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    files: tuple[Path, ...] = Field(min_length=1, description="recording file(s), played in this order",
                                    json_schema_extra={"cli": "positional"})
    rate: float = Field(default=1.0, ge=0, description="speed factor of the original timing (0 = no waiting)")
    lockstep: bool = Field(default=False, description="next frame only after the tracker answered the previous one")
    lockstep_timeout_s: float = Field(
        default=5.0, gt=0, description="lockstep: give up waiting for an answer after this")
    lockstep_startup_wait_s: float = Field(
        default=0.1, gt=0, description="lockstep: wait per frame while the tracker cannot answer (no target yet)")
    wait_subscribers_s: float = Field(
        default=10.0, ge=0, description="wait this long for subscribers before the first message")
    exclude_keys: tuple[str, ...] = Field(default=(), description="recorded keys not to replay, comma separated",
                                          json_schema_extra={"cli_name": "exclude"})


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


def _messages(files: tuple[Path, ...], readers: list[RecordingReader]) -> Iterator[RecordedMessage]:
    for path in files:
        reader = RecordingReader(path)
        readers.append(reader)
        yield from reader


def _wait_for_subscribers(bus: ZenohBus | MemoryBus, channels: dict[str, str], timeout: float) -> None:
    frames = [k for k, s in channels.items() if s == FRAME_TYPE]
    targets = frames or [k for k, s in channels.items() if s in MESSAGE_TYPES]
    deadline = time.monotonic() + timeout
    with ExitStack() as stack:
        for key in targets:
            publisher = stack.enter_context(bus.publisher(Topic(key, MESSAGE_TYPES[channels[key]])))
            if not publisher.wait_for_subscribers(max(0.0, deadline - time.monotonic())):
                log.warning("no subscriber for %s after %.1f s; replaying anyway", key, timeout)


def _say_no_target(init_key: str) -> None:
    log.warning("lockstep: the tracker has answered no frame in %.0f s: it has no target, and this recording "
                "holds no TargetInit on %s; %s", NO_ANSWER_WARN_S, init_key, HOW_TO_GIVE_A_TARGET)


def run_replay(bus: ZenohBus | MemoryBus, settings: ReplaySettings, stopping: threading.Event,
               counters: Counters) -> int:
    missing = [p for p in settings.files if not p.is_file()]
    if missing:
        log.error("recording not found: %s", ", ".join(str(p) for p in missing))
        return 1
    ack_key = bus.keys.tracks.key
    excluded = set(settings.exclude_keys) | ({ack_key} if settings.lockstep else set())
    scanned = scan_channels(settings.files)
    if scanned.foreign or not scanned.replayable:
        for channel in scanned.foreign:
            log.error("replay: foreign channel %s", channel)
        log.error("replay refused: %s", "channels of a foreign encoding (not written by the recorder)"
                  if scanned.foreign else "no recorded bus messages in the file(s)")
        return 2
    channels = {k: s for k, s in scanned.replayable.items() if k not in excluded}
    acks = Acks()
    timing = OriginalTiming(settings.rate)
    init_key = bus.keys.target_init.key
    target = first_target_init(settings.files, init_key) if settings.lockstep and init_key in channels else None
    lockstep = Lockstep(acks, settings.lockstep_timeout_s, settings.lockstep_startup_wait_s, NO_ANSWER_WARN_S,
                        on_silence=None if target is not None else lambda: _say_no_target(init_key))
    if target is not None:
        lockstep.target_frame = target.frame_seq
        log.info("lockstep: the tracker starts from the recording's TargetInit (%s) for frame %d",
                 target.source, target.frame_seq)
    readers: list[RecordingReader] = []
    sent = 0
    with bus.subscribe(bus.keys.tracks, lambda track: acks.ack(track.frame_seq)) if settings.lockstep else ExitStack():
        _wait_for_subscribers(bus, channels, settings.wait_subscribers_s)
        for message in _messages(settings.files, readers):
            if stopping.is_set():
                break
            if message.key in excluded:
                continue
            if target is not None and message.key == init_key and message.log_time_ns == target.log_time_ns:
                continue  # the recording's target, already sent before its frame
            is_frame = message.schema_name == FRAME_TYPE
            if settings.lockstep:
                if is_frame:
                    lockstep.before_frame(stopping)
            else:
                delay = timing.due(message.log_time_ns) - time.monotonic()
                if delay > 0 and stopping.wait(delay):
                    break
            try:
                payload = message.payload
            except DecodeError as error:
                counters.rejected += 1
                log.error("replay: undecodable %s on %s skipped: %s", message.schema_name, message.key, error)
                continue
            if is_frame and target is not None and not target.sent and peek_int(payload, "seq") >= target.frame_seq:
                bus.put_raw(init_key, target.payload)  # target is only set in lockstep
                target.sent = True
                sent += 1
            bus.put_raw(message.key, payload)
            sent += 1
            counters.frames_out += 1
            if settings.lockstep and is_frame:
                lockstep.released(peek_int(payload, "seq"))
        if settings.lockstep and not stopping.is_set():
            lockstep.before_frame(stopping)
    if lockstep.unanswered_at_startup:
        log.info("lockstep: %d frames went out before the tracker had a target", lockstep.unanswered_at_startup)
    if lockstep.timeouts:
        log.warning("lockstep: %d frames timed out waiting for %s (first seq %d)",
                    len(lockstep.timeouts), TargetTrack.__name__, lockstep.timeouts[0])
    damage = [d for reader in readers for d in reader.damage]
    for problem in damage:
        log.error("recording damaged: %s", problem)
    log.info("replayed %d messages from %s", sent, ", ".join(str(p) for p in settings.files))
    return 1 if damage else 0
