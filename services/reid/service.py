"""The re-id bus adapter around :class:`services.reid.core.ReidCore`.

Inputs: frames (latest-only), ``TargetTrack`` (queued, drained each turn: the newest PL decides
whether to search), ``EnrolRequest`` through the ``keys.enrol`` queryable. Outputs:
``TargetInit`` (source ``reid``) after enrolment, when a restarted system finds the stored
person, or when the tracker recovered from PL = 2 onto something that is not the enrolled face;
``Reacquired`` while PL = 2, and ``FaceGallery`` after enrolment and every
``gallery_publish_s``. The gallery is stored atomically at ``gallery_path`` whenever it changes.

Frames nobody needs: idle (PL < 2) with no identity check or body refresh due
(``ReidCore.needs_frame``), a frame of the same payload size as the last accepted one is dropped
unread, not even copied out of Zenoh (``skip_idle_frames``; counted in ``frames_in``, not
``frames_out``). Any other payload is read and gated, so a burst of tiny or garbage frames is
still refused and counted. Lockstep reads every frame: each is answered with ``FrameDone``.

Plausibility (``shared.plausibility``, counted per kind in ``Health``): frames pass the frame gate
(``shared.frame_gate``), tracks must be plausible for the image, and every box re-id sends
(``TargetInit``, ``Reacquired``) or is asked to enrol in must lie inside the image and be at
least ``boxes.min_size_px``: an implausible one is not sent (or the request is refused). Tracks
older than ``track_stale_s`` by their capture stamp (``shared.freshness``) are refused, so a
tracker that publishes old frames' tracks counts as silent.

Recovery: re-id watches the tracker's liveliness token. When a tracker process comes back after
its token went (a crash, a restart by the launcher's watchdog), the new tracker has no target:
re-id searches for the enrolled face at once and sends it the initial target. While the
tracker's ``Health`` announces a long step (its initialisation, ``allowance_s``), re-id sends it
nothing more: it would only start over.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack

import cv2

from services.reid.bodymatch import BodyDecision
from services.reid.core import ReidCore
from services.reid.gallery import Gallery, save_gallery
from services.reid.settings import ReidSettings
from services.reid.steps import Sighting, StepResult
from shared.delivery import TypedPublisher
from shared.frame_gate import FrameGate, FrameLimits
from shared.freshness import CaptureClock, FreshnessSettings
from shared.plausibility import BoxLimits, Implausible, Rejections, TrackLimits, check_box, check_track
from shared.runtime import ServiceRuntime
from shared.schemas import (
    Ack,
    Box,
    EnrolRequest,
    FaceGallery,
    FrameDone,
    Health,
    IdentityCheck,
    Reacquired,
    RGBDFrame,
    TargetInit,
    TargetTrack,
)

log = logging.getLogger("humanfollow.reid")


def to_box(box: tuple[float, float, float, float]) -> Box:
    x, y, w, h = box
    return Box(x=float(x), y=float(y), w=float(max(w, 1.0)), h=float(max(h, 1.0)))


class ReidService:
    """Subscriptions, publishers and one loop turn (:meth:`poll`) over any bus."""

    def __init__(self, rt: ServiceRuntime, core: ReidCore, settings: ReidSettings,
                 clock: Callable[[], float] = time.monotonic, boxes: BoxLimits | None = None,
                 frames: FrameLimits | None = None, tracks: TrackLimits | None = None) -> None:
        self.rt = rt
        self.core = core
        self.settings = settings
        self._clock = clock
        self.boxes = boxes or BoxLimits()
        self.track_limits = tracks or TrackLimits()
        self.rejections = Rejections(rt.counters, log)
        self._gate = FrameGate(frames or FrameLimits())
        self._track_clock = CaptureClock(FreshnessSettings(max_age_s=settings.track_stale_s))
        self._image_size: tuple[int, int] | None = None
        self._accepted_size = -1   # payload bytes of the last frame through the gate
        self._seq = 0
        self._last_gallery_publish_s = -float("inf")
        self._tracker_gone = False
        self._tracker_restarted = threading.Event()
        self._tracker_busy = False
        self._held: list[TargetTrack] = []   # lockstep: tracks of frames not yet processed
        self._last_body: BodyDecision | None = None   # the latest body search's decision, for Health
        self._stack = ExitStack()

    def __enter__(self) -> ReidService:
        bus, keys = self.rt.bus, self.rt.keys
        enter = self._stack.enter_context
        self._frames = enter(bus.latest(keys.frames, lazy=True))
        self._tracks = enter(bus.queue(keys.tracks))
        self._inits = enter(bus.publisher(keys.target_init))
        self._reacquired = enter(bus.publisher(keys.reacquired))
        self._identity = enter(bus.publisher(keys.identity_check, reliable=True))
        self._gallery = enter(bus.publisher(keys.gallery))
        self._done: TypedPublisher[FrameDone] | None = (
            enter(bus.publisher(keys.frame_done, reliable=True)) if self.settings.lockstep else None)
        enter(bus.serve(keys.enrol, self.request_enrol))
        enter(bus.watch_alive(self._on_alive))
        enter(bus.subscribe(keys.health("tracker"), self._on_tracker_health))
        return self

    def _on_tracker_health(self, health: Health) -> None:
        """(bus thread) An announced long step of the tracker is its initialisation."""
        self._tracker_busy = health.allowance_s > 0

    def _on_alive(self, service: str, alive: bool) -> None:
        """Liveliness of the services (bus thread): note a tracker that comes back."""
        if service != "tracker":
            return
        if not alive:
            self._tracker_gone = True
            log.warning("the tracker's liveliness token went")
        elif self._tracker_gone:
            self._tracker_gone = False
            self._tracker_restarted.set()

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    # --- queryable ---------------------------------------------------------------------------
    def request_enrol(self, request: EnrolRequest) -> Ack:
        """Start a (re-)enrolment; runs on the bus thread, so it only hands the box over."""
        size = self._image_size
        problem = None if request.box is None or size is None else check_box(request.box, size, self.boxes)
        if problem is not None:
            self.rejections.reject(problem, what="enrol request")
            return Ack(stamp_ns=time.time_ns(), seq=self._next_seq(), ok=False, detail=str(problem))
        box = None if request.box is None else (request.box.x, request.box.y, request.box.w,
                                                request.box.h)
        self.core.request_enrol(box)
        where = f"the face inside {box}" if box else "the largest face near the centre"
        log.info("enrol request: %s", where)
        return Ack(stamp_ns=time.time_ns(), seq=self._next_seq(), ok=True,
                   detail=f"enrolling {where} over the next frames")

    # --- loop --------------------------------------------------------------------------------
    def poll(self, timeout: float = 0.1) -> StepResult | None:
        """One turn: read tracks, process the newest frame if any, publish what it produced."""
        if self.settings.lockstep:
            return self._poll_lockstep(timeout)
        now = self._clock()
        self._on_tracker_events(now)
        tracks = [track for track in self._tracks.drain() if self._plausible(track, now)]
        if tracks:
            self.core.on_track(tracks[-1], now)
        self._housekeeping()
        skipped = self._frames.skipped
        frame = self._frames.get(timeout=timeout, skip=self._skippable)
        self.rt.counters.frames_in += self._frames.skipped - skipped
        if frame is None:
            return None
        result = self._process(frame, self._clock())
        if result is not None:
            self._publish(result)
        return result

    def _poll_lockstep(self, timeout: float) -> StepResult | None:
        """Lockstep (the source waits for :class:`FrameDone`): time is the frame's capture stamp, the
        tracks are those of the frames before it (a track of this frame or a later one waits for
        the next turn, whenever it arrived), and every frame is answered, after what it produced."""
        frame = self._frames.get(timeout=timeout)
        if frame is None:
            return None
        now = frame.stamp_ns / 1e9
        self._on_tracker_events(now, busy=False)  # the source waits for the tracker: its init takes no time
        self._held += self._tracks.drain()
        earlier = [track for track in self._held if track.frame_seq < frame.seq]
        self._held = [track for track in self._held if track.frame_seq == frame.seq]  # later: a restarted source's
        tracks = [track for track in earlier if self._plausible(track, now)]
        if tracks:
            self.core.on_track(tracks[-1], now)
        self._housekeeping()
        result = self._process(frame, now)
        sent = result is not None and self._publish(result)
        assert self._done is not None  # declared in __enter__ for lockstep
        self._done.put(FrameDone(stamp_ns=frame.stamp_ns, seq=self._next_seq(), frame_seq=frame.seq,
                                 service="reid", sent_target=sent))
        return result

    def _skippable(self, size: int) -> bool:
        """A frame the core has no use for now, of the size of the last accepted one (a frame of
        another size, garbage or geometry, is read and goes through the gate, to be counted)."""
        return (self.settings.skip_idle_frames and size == self._accepted_size
                and not self.core.needs_frame(self._clock()))

    def _on_tracker_events(self, now: float, busy: bool = True) -> None:
        if self._tracker_restarted.is_set():
            self._tracker_restarted.clear()
            self._tracks.drain()  # the old tracker's last words
            self._held = []
            self.core.on_tracker_restarted()
        if busy and self._tracker_busy:
            self.core.on_tracker_busy(now)

    def _housekeeping(self) -> None:
        """The dropped-frames count for Health, and the gallery re-published when due."""
        self.rt.counters.dropped = self._frames.dropped
        if self.core.gallery is not None and self._clock() - self._last_gallery_publish_s >= (
                self.settings.gallery_publish_s):
            self._publish_gallery(self.core.gallery)

    def _process(self, frame: RGBDFrame, now: float) -> StepResult | None:
        """The frame through the gate and the core; None if refused or it failed."""
        self.rt.counters.frames_in += 1
        problem = self._gate.check(frame)
        if problem is not None:
            self.rejections.reject(problem, what=f"frame {frame.seq}")
            return None
        self._image_size = (frame.intrinsics.width, frame.intrinsics.height)
        self._accepted_size = self._frames.last_size
        try:
            result = self.core.on_frame(frame, now)
        except (cv2.error, ValueError) as error:
            self.rt.counters.rejected += 1
            log.error("frame %d could not be processed: %s", frame.seq, error)
            return None
        self.rt.counters.frames_out += 1
        return result

    def _plausible(self, track: TargetTrack, now: float) -> bool:
        problem = None if self._image_size is None else check_track(track, self._image_size, self.track_limits)
        if problem is None:
            judged = self._track_clock.judge(track.stamp_ns, now)
            if not judged.accepted:
                problem = Implausible(f"track-{judged.verdict}", f"track {track.seq} is {judged.age_s:.3f} s old "
                                                                 "by its capture stamp")
        if problem is not None:
            self.rejections.reject(problem, what=f"track {track.seq}")
        return problem is None

    def _box_ok(self, found: Sighting, what: str) -> bool:
        """Re-id's own boxes are checked too before they can re-target the tracker."""
        problem = None if self._image_size is None else check_box(to_box(found.body.box), self._image_size,
                                                                   self.boxes)
        if problem is not None:
            self.rejections.reject(problem, what=f"re-id's own {what}")
        return problem is None

    def _publish(self, result: StepResult) -> bool:
        """Publish what the step produced; True if it sent the tracker a target."""
        sent = False
        if result.gallery is not None:
            self._store(result.gallery)
            self._publish_gallery(result.gallery)
        if result.initial_target is not None and self._box_ok(result.initial_target, "init"):
            self._inits.put(self._target_init(result.initial_target))
            sent = True
        if result.correction is not None and self._box_ok(result.correction, "correction"):
            self._inits.put(self._target_init(result.correction))
            sent = True
        if result.reacquired is not None and self._box_ok(result.reacquired, "reacquired box"):
            self._reacquired.put(self._reacquired_message(result.reacquired))
            sent = True
        if result.identity is not None:
            self._publish_identity(result)
        if result.enrol_failed is not None:
            self.rt.set_state("degraded", f"enrolment failed: {result.enrol_failed}")
        elif self.core.gallery is None:
            self.rt.set_state("degraded", "no person enrolled")
        else:
            self._last_body = result.body_decision or self._last_body
            body = "" if self._last_body is None else f"; last {self._last_body.summary()}"
            self.rt.set_state("running", f"{result.mode.value}, gallery of {len(self.core.gallery)} faces and "
                                         f"{len(self.core.body.gallery)} body looks (look-alike risk "
                                         f"{self.core.body.gallery.risk:.2f}){body}")
        return sent

    def _publish_identity(self, result: StepResult) -> None:
        check = result.identity
        assert check is not None
        if check.verdict != "confirmed":
            log.warning("identity check of track %d: %s (%s)", check.track_id, check.verdict, check.detail)
        self._identity.put(IdentityCheck(stamp_ns=max(0, result.identity_stamp_ns), seq=self._next_seq(),
                                         frame_seq=max(0, result.identity_frame_seq), track_id=check.track_id,
                                         verdict=check.verdict, similarity=max(-1.0, min(1.0, check.similarity)),
                                         detail=check.detail))

    def _store(self, gallery: Gallery) -> None:
        try:
            save_gallery(gallery, self.settings.gallery_path)
            log.info("gallery of %s saved to %s", gallery.person_id, self.settings.gallery_path)
        except OSError as error:
            log.error("cannot save the gallery to %s: %s", self.settings.gallery_path, error)
            self.rt.set_state("degraded", f"gallery not saved: {error}")

    def _publish_gallery(self, gallery: Gallery) -> None:
        self._last_gallery_publish_s = self._clock()
        self._gallery.put(FaceGallery(stamp_ns=time.time_ns(), seq=self._next_seq(),
                                      person_id=gallery.person_id,
                                      embeddings=gallery.embeddings.copy()))

    def _target_init(self, found: Sighting) -> TargetInit:
        return TargetInit(stamp_ns=found.stamp_ns, seq=self._next_seq(), frame_seq=found.frame_seq,
                          box=to_box(found.body.box), source="reid")

    def _reacquired_message(self, found: Sighting) -> Reacquired:
        match = found.body_match
        return Reacquired(stamp_ns=found.stamp_ns, seq=self._next_seq(), frame_seq=found.frame_seq,
                          box=to_box(found.body.box), face_box=to_box(found.face_box),
                          similarity=max(-1.0, min(1.0, found.similarity)),
                          depth_m=found.body.face_depth_m, cue="face" if match is None else "body",
                          body_score=None if match is None else match.score,
                          body_next_best=None if match is None else match.next_best,
                          body_risk=None if match is None else match.risk,
                          body_margin=None if match is None else match.margin,
                          body_descriptor=None if match is None else match.descriptor,
                          body_embedding=None if match is None else match.embedding,
                          reason="face match" if match is None else match.summary())

    def run(self) -> None:
        while not self.rt.stopping.is_set():
            self.poll()
