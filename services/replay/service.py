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
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from services.replay.player import Acks, Lockstep, OriginalTiming, Progress
from services.replay.readahead import ReadAhead
from services.replay.scan import FRAME_TYPE, RecordedTarget, first_target_init, frame_total, scan_channels
from shared.bus import ZenohBus
from shared.codec import MESSAGE_TYPES, DecodeError
from shared.keys import Topic
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordedMessage, RecordingReader
from shared.recording.peek import peek_int
from shared.runtime import Counters
from shared.schemas import TargetTrack

__all__ = ["ReplaySettings", "first_target_init", "run_replay", "scan_channels"]
log = logging.getLogger("humanfollow.replay")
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
    progress_every: int = Field(
        default=100, ge=0, description="a progress line every this many frames (0 = only the last line)")
    exclude_keys: tuple[str, ...] = Field(default=(), description="recorded keys not to replay, comma separated",
                                          json_schema_extra={"cli_name": "exclude"})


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


def _send(bus: ZenohBus | MemoryBus, key: str, payload: bytes, is_frame: bool, target: RecordedTarget | None,
          init_key: str) -> int:
    """Put one message (the recording's target first, before the frame it names); how many went out."""
    sent = 0
    if is_frame and target is not None and not target.sent and peek_int(payload, "seq") >= target.frame_seq:
        bus.put_raw(init_key, target.payload)  # target is only set in lockstep
        target.sent = True
        sent += 1
    bus.put_raw(key, payload)
    return sent + 1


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
    progress = Progress(frame_total(settings.files), settings.progress_every, time.monotonic())
    sent = 0

    def keep(message: RecordedMessage) -> bool:
        if message.key in excluded:
            return False
        # the recording's target is sent before its frame, not again in its recorded place
        return target is None or message.key != init_key or message.log_time_ns != target.log_time_ns

    with bus.subscribe(bus.keys.tracks, lambda track: acks.ack(track.frame_seq)) if settings.lockstep else ExitStack():
        _wait_for_subscribers(bus, channels, settings.wait_subscribers_s)
        progress.start = time.monotonic()
        with ReadAhead(_messages(settings.files, readers), keep) as ahead:
            for message, payload in ahead:
                if stopping.is_set():
                    break
                is_frame = message.schema_name == FRAME_TYPE
                waiting = time.monotonic()
                if settings.lockstep:
                    if is_frame:
                        lockstep.before_frame(stopping)
                else:
                    delay = timing.due(message.log_time_ns) - time.monotonic()
                    if delay > 0 and stopping.wait(delay):
                        break
                progress.waited_s += time.monotonic() - waiting
                if isinstance(payload, DecodeError):
                    counters.rejected += 1
                    log.error("replay: undecodable %s on %s skipped: %s", message.schema_name, message.key, payload)
                    continue
                sent += _send(bus, message.key, payload, is_frame, target, init_key)
                if is_frame:
                    counters.frames_out += 1
                    if settings.lockstep:
                        lockstep.released(peek_int(payload, "seq"))
                    line = progress.frame(message.publish_time_ns, time.monotonic())
                    if line:
                        log.info("replay: %s", line)
        if settings.lockstep and not stopping.is_set():
            waiting = time.monotonic()
            lockstep.before_frame(stopping)
            progress.waited_s += time.monotonic() - waiting
    log.info("replay: %s", progress.summary(time.monotonic()))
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
