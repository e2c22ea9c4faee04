"""The recorder's bus adapter: raw subscriptions -> a bounded queue -> ``RecordingWriter``.

The Zenoh callback only timestamps and enqueues (log_time = receive time); the main loop
writes, flushes every ``flush_interval_s`` and, on stop, drains the queue and finishes the file
(footer and index). If the disk cannot keep up, the queue bound drops the newest messages,
counted in ``Health.dropped`` and logged. Overlapping key expressions (``a/**`` and ``a/b``) give
one subscription each, but a key is handled only by the first expression that matches it, so
every message is written once.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

from pydantic import BaseModel, ConfigDict, Field

from shared.bus import ZenohBus
from shared.membus import MemoryBus, key_matches
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.recording.peek import peek_int
from shared.runtime import Counters

log = logging.getLogger("humanfollow.recorder")


class RecorderSettings(BaseModel):
    """What to record and where."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    writer: WriterSettings = Field(description="output file, chunking, flushing, rotation",
                                   json_schema_extra={"cli": "flatten"})
    key_exprs: tuple[str, ...] = Field(
        default=(), description="Zenoh key expressions, comma separated (empty = everything of the robot)",
        json_schema_extra={"cli_name": "keys"})
    queue_size: int = Field(
        default=2048, gt=0,
        description="messages buffered between the bus and the disk (about 25 a frame: 2048 hold ~5 s of "
                    "15 Hz frames, ~120 MB, so a loaded machine's slow compression drops nothing)")
    niceness: int = Field(
        default=0, ge=0, le=19,
        description="run below the control loop's CPU priority (a Unix nice increment), so compressing frames "
                    "never delays the tracker or motion on a CPU-bound robot; the queue must then absorb the "
                    "lag (at +5 and load 14 on 2 cores a 1200-frame run dropped 316 messages); 0 = same priority")


class Intake:
    """Thread-safe hand-off from the bus callback to the writer loop."""

    def __init__(self, size: int) -> None:
        self.items: queue.Queue[tuple[str, bytes, str, int]] = queue.Queue(maxsize=size)
        self.dropped = 0

    def offer(self, key: str, payload: bytes, kind: str | None) -> None:
        try:
            self.items.put_nowait((key, payload, kind or "", time.time_ns()))
        except queue.Full:
            self.dropped += 1
            if self.dropped in (1, 10, 100) or self.dropped % 1000 == 0:
                log.warning("recorder queue full: %d messages dropped so far", self.dropped)


def write_pending(intake: Intake, writer: RecordingWriter, timeout: float, counters: Counters) -> int:
    """Write what arrived (waiting up to ``timeout`` for the first); returns messages written."""
    written = 0
    try:
        item = intake.items.get(timeout=timeout)
    except queue.Empty:
        writer.tick()
        return 0
    while True:
        key, payload, kind, received_ns = item
        writer.write(key, payload, kind, received_ns, peek_int(payload, "stamp_ns"))
        written += 1
        counters.frames_in += 1
        counters.frames_out += 1
        try:
            item = intake.items.get_nowait()
        except queue.Empty:
            break
    counters.dropped = intake.dropped
    counters.rejected = writer.rejected
    writer.tick()
    return written


def first_match_only(exprs: tuple[str, ...], index: int,
                     offer: Callable[[str, bytes, str | None], None]) -> Callable[[str, bytes, str | None], None]:
    """``offer`` for subscription ``index``, skipping keys that an earlier expression also matches."""
    earlier = exprs[:index]

    def offer_once(key: str, payload: bytes, kind: str | None) -> None:
        if not any(key_matches(expr, key) for expr in earlier):
            offer(key, payload, kind)

    return offer_once


def distinct(exprs: tuple[str, ...]) -> tuple[str, ...]:
    """The expressions without repeats, in order."""
    return tuple(dict.fromkeys(exprs))


def run_recorder(bus: ZenohBus | MemoryBus, settings: RecorderSettings, stopping: threading.Event,
                 counters: Counters) -> int:
    exprs = distinct(settings.key_exprs or (bus.keys.everything,))
    intake = Intake(settings.queue_size)
    writer = RecordingWriter(settings.writer)
    subscriptions = [bus.subscribe_raw(expr, first_match_only(exprs, i, intake.offer)) for i, expr in enumerate(exprs)]
    log.info("recording %s to %s", ", ".join(exprs), settings.writer.path)
    try:
        while not stopping.is_set():
            write_pending(intake, writer, 0.02, counters)
    finally:
        for subscription in subscriptions:
            subscription.close()
        while write_pending(intake, writer, 0.0, counters):
            pass
        writer.close()
    log.info("recorded %d messages in %s (%d dropped)", writer.messages_written,
             ", ".join(str(p) for p in writer.files), intake.dropped)
    return 0
