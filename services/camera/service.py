"""The camera's bus adapter: pace a source, publish ``RGBDFrame`` (and dataset ground truth).

File sources (datasets, videos, bags, recordings) are paced by their own frame times, or by
``rate_hz``; a live device delivers at its own pace. ``stamp_ns`` is the wall-clock capture
time: the device's arrival time for live sources, the moment the frame is released for file
sources (so the rest of the system sees a live camera). ``seq`` counts published frames from 0;
ground truth carries that ``seq`` as ``frame_seq``. A damaged input ends the run after every
good frame was published: one error line naming the file and frame, exit status 1.
"""

from __future__ import annotations

import logging
import threading
import time

from pydantic import BaseModel, ConfigDict, Field

from services.camera.frames import FrameSource, SourceError, SourceFrame
from shared.bus import ZenohBus
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import GroundTruth, RGBDFrame

log = logging.getLogger("humanfollow.camera")


class CameraSettings(BaseModel):
    """What the camera publishes and how fast."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    source: str = Field(description="source spec, e.g. otb:/data/Girl (see services.camera.sources)")
    rate_hz: float | None = Field(
        default=None, ge=0, description="frames/s instead of the source's timing; 0 = unpaced",
        json_schema_extra={"cli_name": "rate"})
    compress: bool = Field(default=False, description="JPEG colour and zstd depth on the wire (offboard links)")
    max_frames: int = Field(default=0, ge=0, description="stop after this many frames (0 = whole source)")
    frame_id: str = Field(default="camera", description="frame_id of published frames")
    wait_subscribers_s: float = Field(
        default=5.0, ge=0, description="file sources: wait this long for a frame subscriber before the first frame")


class Pacer:
    """When each frame is due: source time offsets (or 1/rate) from the first frame, monotonic clock.

    A frame more than ``MAX_LAG_S`` late (slow disk, busy CPU) moves the schedule on instead of
    releasing the backlog in a burst that a latest-only consumer would mostly drop.
    """

    MAX_LAG_S = 0.1

    def __init__(self, rate_hz: float | None, live: bool) -> None:
        self.rate_hz = rate_hz
        self.live = live
        self._start: float | None = None
        self._first_ns = 0

    def due(self, frame: SourceFrame, count: int) -> float:
        """Monotonic time at which frame number ``count`` (0-based) should be released."""
        now = time.monotonic()
        if self._start is None:
            self._start, self._first_ns = now, frame.time_ns
        if self.live or self.rate_hz == 0:
            return now
        if self.rate_hz is not None:
            offset = count / self.rate_hz
        else:
            offset = max(0, frame.time_ns - self._first_ns) / 1e9
        if self._start + offset < now - self.MAX_LAG_S:
            self._start = now - offset
        return self._start + offset


def to_message(frame: SourceFrame, seq: int, stamp_ns: int, frame_id: str) -> RGBDFrame:
    return RGBDFrame(stamp_ns=stamp_ns, seq=seq, frame_id=frame_id, intrinsics=frame.intrinsics,
                     rgb=frame.rgb, depth=frame.depth)


def truth_message(frame: SourceFrame, seq: int, stamp_ns: int, frame_id: str) -> GroundTruth | None:
    """Dataset truth for the published frame ``seq``; visible_fraction is 1 when present, 0 when absent."""
    if frame.truth is None:
        return None
    box = frame.truth.target_box
    return GroundTruth(stamp_ns=stamp_ns, seq=seq, frame_id=frame_id, frame_seq=seq, target_box=box,
                       visible_fraction=1.0 if box is not None else 0.0)


def run_camera(bus: ZenohBus | MemoryBus, source: FrameSource, settings: CameraSettings, stopping: threading.Event,
               counters: Counters) -> int:
    """Publish the source until it ends, ``max_frames`` or ``stopping``; 0 on success, 1 on damaged input."""
    keys = bus.keys
    if source.live and settings.rate_hz is not None:
        log.warning("--rate is ignored for the live source %s: it delivers at its own pace", source.name)
    pacer = Pacer(settings.rate_hz, source.live)
    # recorded data must arrive whole (wait rather than drop when congested); live frames may drop
    frames_publisher = bus.publisher(keys.frames, compress=settings.compress, reliable=not source.live)
    with frames_publisher as frames, bus.publisher(keys.ground_truth) as truths:
        if not source.live and settings.wait_subscribers_s > 0:
            matched = frames.wait_for_subscribers(settings.wait_subscribers_s)
            if not matched:
                log.warning("no subscriber for %s after %.1f s; publishing anyway", keys.frames.key,
                            settings.wait_subscribers_s)
        count = 0
        try:
            for frame in source:
                delay = pacer.due(frame, count) - time.monotonic()
                if delay > 0 and stopping.wait(delay):
                    break
                if stopping.is_set():
                    break
                stamp = frame.time_ns if source.live else time.time_ns()
                counters.frames_in += 1
                frames.put(to_message(frame, count, stamp, settings.frame_id))
                truth = truth_message(frame, count, stamp, settings.frame_id)
                if truth is not None:
                    truths.put(truth)
                counters.frames_out += 1
                count += 1
                if settings.max_frames and count >= settings.max_frames:
                    break
        except SourceError as error:
            log.error("camera source failed after %d frames: %s", count, error)
            return 1
        finally:
            source.close()
    log.info("camera: %s ended after %d frames", source.name, count)
    return 0
