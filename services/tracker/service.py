"""The tracker's bus adapter around :class:`services.tracker.following.Following`.

Inputs: frames (latest-only: never a stale frame), a ``TargetInit`` (re-id after enrolment on
``keys.target_init``, an operator request through the ``keys.tracker_init`` queryable, a
``--init-box``, or the first ``GroundTruth`` box), and ``Reacquired`` from re-identification
(accepted while PL >= 1, ignored while PL = 0 because the tracker is credible again), and re-id's
``IdentityCheck`` of the tracked box at PL 0 (issue 19: a failed check gives PL 1 at once, a
confirmed mismatch PL 2; checks of an older track are ignored). Output: one ``TargetTrack`` per
processed frame on ``keys.tracks``. An init names the frame its box belongs to (``frame_seq``):
the tracker starts on that frame if it is among the last few (:mod:`services.tracker.inits`).
The settings: :mod:`services.tracker.adapter_settings`.

Every frame a source numbered is a TargetTrack, dropped (a gap in the ``seq`` of the frames taken:
overwritten in the latest-only slot or lost on the way; no target yet; a track made stale by an
initialisation, below) or rejected (refused, below, or the tracker failed on it: logged, and the
loop goes on). A refused frame moves no ``seq`` bookkeeping (:mod:`services.tracker.accounting`).

Bad input is refused at the door and counted per kind in ``Health`` (``shared.plausibility``),
and the tracker goes on with the next good input:

- a frame whose size or intrinsics are implausible, or change mid-stream without a restart of
  the stream (``shared.frame_gate``);
- a frame older than ``freshness.max_age_s`` by its capture stamp when it is read
  (``shared.freshness``), e.g. a backlog delivered after a freeze. While there is no target, and
  right after an initialisation (which may take longer than the limit while a lockstep source
  waits for it), the next frame is the clock's new reference. A track that took long to compute
  is still published: its consumers judge its stamp. But live (not ``lockstep``), a track an
  initialisation (0.3-2.5 s) made older than ``init_track_max_age_s`` is not sent if a newer frame
  came meanwhile (dropped; Health's detail says so): motion took such a first track as fresh and
  then refused newer ones as ahead (the setting's description). A source that sent nothing newer
  waits for it (a replay in lockstep): it is answered;
- an init whose box is not inside the image or smaller than ``boxes.min_size_px`` (the old
  target stays).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from contextlib import ExitStack
from typing import Self

from services.tracker.accounting import FrameAccount
from services.tracker.adapter_settings import AdapterSettings
from services.tracker.following import Following, FrameVerdict
from services.tracker.inits import InitSlot, NoTargetWatch
from services.tracker.pl_log import PLChangeLog
from shared.frame_gate import FrameGate
from shared.freshness import CaptureClock
from shared.plausibility import Implausible, Rejections, check_box
from shared.runtime import ServiceRuntime
from shared.schemas import Ack, Box, GroundTruth, IdentityCheck, Reacquired, RGBDFrame, TargetInit, TargetTrack

log = logging.getLogger("humanfollow.tracker")

INIT_ALLOWANCE_S = 10.0
"""An ECO initialisation (feature extraction, factorised-convolution optimisation) takes 0.3-2.5 s
here depending on the load; the loop shows no progress meanwhile, and may show none this long."""

TRUTH_WAIT_S = 0.2
"""--init-from-groundtruth: how long a frame waits for its own GroundTruth (published just after it),
so the frame the tracker starts on does not depend on which of the two arrived first."""


class TrackerService:
    """Subscriptions, the pending init, and one loop turn (:meth:`poll`), over any bus."""

    def __init__(self, rt: ServiceRuntime, following: Following, settings: AdapterSettings,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.rt = rt
        self.following = following
        self.settings = settings
        self._clock = clock
        self._inits_due = InitSlot(settings.frame_history, settings.init_wait_s, clock)
        self._image_size: tuple[int, int] | None = None
        self._seq = 0
        self._ack_seq = 0
        self._no_target = NoTargetWatch(clock, log)
        self.account = FrameAccount(log)
        self.ignored_reacquired = 0
        self.identity_failures = 0
        self.rejections = Rejections(rt.counters, log)
        self._gate = FrameGate(settings.frames)
        self._frame_clock = CaptureClock(settings.freshness)
        self._pl_log = PLChangeLog(log)
        self._stack = ExitStack()
        if settings.init_box is not None:
            x, y, w, h = settings.init_box
            self._queue_init(TargetInit(stamp_ns=0, seq=0, frame_seq=0, box=Box(x=x, y=y, w=w, h=h),
                                        source="operator"))

    # --- subscriptions -----------------------------------------------------------------------------
    def __enter__(self) -> Self:
        bus, keys = self.rt.bus, self.rt.keys
        enter = self._stack.enter_context
        self._frames = enter(bus.latest(keys.frames))
        self._inits = enter(bus.queue(keys.target_init))
        self._reacquired = enter(bus.queue(keys.reacquired))
        self._identity = enter(bus.queue(keys.identity_check))
        self._truth = enter(bus.queue(keys.ground_truth)) if self.settings.init_from_groundtruth else None
        self._truth_seen = -1   # the newest frame whose GroundTruth was read
        self._tracks = enter(bus.publisher(keys.tracks))
        enter(bus.serve(keys.tracker_init, self.request_init))
        return self

    def __exit__(self, *exc: object) -> None:
        self._stack.close()

    # --- inits ---------------------------------------------------------------------------------------
    def _queue_init(self, init: TargetInit) -> None:
        """Make ``init`` the pending one; an implausible box for the known image is refused here,
        so it cannot displace a good init still waiting for its frame (issue 14: the bad-input
        attack sends three forged inits every 60 ms; each used to replace the pending one)."""
        if self._image_size is not None and not self._plausible_init(init, self._image_size):
            return
        self._inits_due.queue(init)
        log.info("init queued from %s: box %s for frame %d", init.source, init.box, init.frame_seq)

    def request_init(self, init: TargetInit) -> Ack:
        """The operator's queryable: check the box against the image size, queue it, acknowledge."""
        self._ack_seq += 1
        size = self._image_size
        problem = None if size is None else check_box(init.box, (size[1], size[0]), self.settings.boxes)
        if problem is not None:
            self.rejections.reject(problem, what=f"init from {init.source}")
            return Ack(stamp_ns=time.time_ns(), seq=self._ack_seq, ok=False, detail=str(problem))
        self._queue_init(init)
        return Ack(stamp_ns=time.time_ns(), seq=self._ack_seq, ok=True,
                   detail=f"tracking starts on frame {init.frame_seq} or the newest after it")

    def _on_reacquired(self, found: Reacquired) -> None:
        if self.following.active and self.following.pl == 0:
            self.ignored_reacquired += 1
            log.info("reacquired box for frame %d ignored: tracking is credible", found.frame_seq)
            return
        self._queue_init(TargetInit(stamp_ns=found.stamp_ns, seq=found.seq, frame_id=found.frame_id,
                                    frame_seq=found.frame_seq, box=found.box, source="reid"))

    def _on_identity(self, check: IdentityCheck) -> None:
        """Re-id's identity check: a failed one -> PL 1, a confirmed mismatch -> PL 2 (no learning)."""
        if check.verdict == "confirmed" or not self.following.active or check.track_id != self.following.track_id:
            return
        before = self.following.pl
        after = self.following.credibility.identity_failed(check.verdict == "mismatch", check.stamp_ns / 1e9)
        self.identity_failures += 1
        log.warning("identity check of track %d on frame %d: %s (%s): PL %d -> %d", check.track_id,
                    check.frame_seq, check.verdict, check.detail, before, after)

    def _collect_events(self) -> None:
        for init in self._inits.drain():
            self._queue_init(init)
        for found in self._reacquired.drain():
            self._on_reacquired(found)
        for check in self._identity.drain():
            self._on_identity(check)
        if self._truth is not None:
            for truth in self._truth.drain():
                if self._start_from_truth(truth):
                    break

    def _start_from_truth(self, truth: GroundTruth) -> bool:
        """Queue the init of the first truth with a target box (then stop reading the truth)."""
        self._truth_seen = max(self._truth_seen, truth.frame_seq)
        if truth.target_box is None or self._truth is None:
            return False
        self._queue_init(TargetInit(stamp_ns=truth.stamp_ns, seq=truth.seq, frame_seq=truth.frame_seq,
                                    box=truth.target_box, source="groundtruth"))
        self._truth.close()
        self._truth = None
        return True

    def _await_truth_of(self, frame_seq: int) -> None:
        deadline = time.monotonic() + TRUTH_WAIT_S
        while self._truth is not None and self._truth_seen < frame_seq:
            truth = self._truth.get(timeout=max(0.0, deadline - time.monotonic()))
            if truth is None:
                return
            self._start_from_truth(truth)

    # --- one loop turn -----------------------------------------------------------------------------
    def poll(self, timeout: float | None = None) -> TargetTrack | None:
        """Wait for the newest frame, process it; the published track, or None."""
        self._collect_events()
        frame = self._frames.get(self.settings.poll_timeout_s if timeout is None else timeout)
        if frame is None:
            return None
        received = self._clock()
        self._collect_events()  # and what came while it waited: an init sent just before this frame starts on it
        self._await_truth_of(frame.seq)
        self.rt.counters.frames_in += 1
        if not self._admit(frame, received):
            self.account.refused(frame.seq)   # its seq may be forged: it moves no bookkeeping
            return None
        try:
            track = self.process(frame, received)
        except Exception:  # a bad frame must not stop the service; logged in full with its traceback
            self.rt.counters.rejected += 1
            self.account.refused(frame.seq)
            log.exception("frame %d could not be tracked", frame.seq)
            return None
        else:
            self.account.taken(frame.seq)
        finally:
            self.rt.counters.dropped = self.account.dropped + self._no_target.frames
        if track is not None:
            self.rt.counters.frames_out += 1
        return track

    def _admit(self, frame: RGBDFrame, received_s: float) -> bool:
        """The frame gate and the freshness check; a refused frame is counted and skipped."""
        problem = self._gate.check(frame)
        if problem is None and not self.following.active:
            self._frame_clock.restart()  # nothing to track yet: any frame may start it (a lockstep source waits)
        if problem is None and not self.settings.lockstep:
            judged = self._frame_clock.judge(frame.stamp_ns, received_s)
            if not judged.accepted:
                problem = Implausible(f"frame-{judged.verdict}",
                                      f"frame {frame.seq} is {judged.age_s:.3f} s old by its capture stamp "
                                      f"(limit {self.settings.freshness.max_age_s:g} s)")
        if problem is not None:
            self.rejections.reject(problem, what=f"frame {frame.seq}")
        return problem is None

    def process(self, frame: RGBDFrame, received_s: float) -> TargetTrack | None:
        size = frame.rgb.shape[:2]
        if self._image_size is not None and size != self._image_size and self.following.active:
            log.warning("the camera restarted with %dx%d frames: the target (in %dx%d pixels) is dropped",
                        size[1], size[0], self._image_size[1], self._image_size[0])
            self.following.stop()
        self._image_size = size
        self._inits_due.remember(frame)
        due = self._inits_due.take(frame)
        if due is not None and not self._plausible_init(due[0], size):
            due = None
        verdict: FrameVerdict | None = None
        initialised = False
        if due is not None:
            init, image = due
            on_this_frame = image is frame.rgb
            try:
                with self.rt.long_step(INIT_ALLOWANCE_S):  # the watchdog must not take it for a hang
                    started = self.following.start(image, (init.box.x, init.box.y, init.box.w, init.box.h),
                                                   frame.depth if on_this_frame else None,
                                                   frame.intrinsics.depth_scale)
            except Exception as error:  # noqa: BLE001 - a bad box must not stop the service; old target stays
                self.rt.counters.rejected += 1
                log.error("init from %s on box %s failed: %s", init.source, init.box, error)
            else:
                initialised = True
                self._frame_clock.restart()
                self.rt.set_state("running", f"tracking (track {started.track_id}, from {init.source})")
                if on_this_frame:
                    verdict = started
        if not self.following.active:
            self._no_target.frame()
            self.rt.set_state("running", "waiting for a target")
            return None
        self._no_target.found()
        if verdict is None:
            verdict = self.following.step(frame.rgb, frame.stamp_ns / 1e9, frame.depth,
                                          frame.intrinsics.depth_scale, (frame.intrinsics.fx, frame.intrinsics.cx))
        if verdict.assessment.changed:
            self._pl_log.changed(frame.seq, verdict.assessment, self._clock())
            self.rt.set_state("running", f"tracking (track {verdict.track_id}), PL {verdict.assessment.pl}")
        if initialised and self._stale_after_init(frame, received_s):
            return None
        return self._publish(frame, verdict, received_s)

    def _stale_after_init(self, frame: RGBDFrame, received_s: float) -> bool:
        """Live, a track an initialisation made stale while a newer frame came is not sent (docstring)."""
        late_s = self._clock() - received_s
        if self.settings.lockstep or late_s <= self.settings.init_track_max_age_s or not self._frames.waiting:
            return False
        self.account.not_sent += 1
        detail = f"the track of frame {frame.seq} not sent: {late_s:.2f} s old after the initialisation"
        log.warning("%s; the newest frame is tracked next", detail)
        self.rt.set_state("running", f"tracking (track {self.following.track_id}); {detail}")
        return True

    def _plausible_init(self, init: TargetInit, size: tuple[int, int]) -> bool:
        problem = check_box(init.box, (size[1], size[0]), self.settings.boxes)
        if problem is not None:
            self.rejections.reject(problem, what=f"init from {init.source}")
        return problem is None

    def _publish(self, frame: RGBDFrame, verdict: FrameVerdict, received_s: float) -> TargetTrack:
        self._seq += 1
        track = verdict.to_track(stamp_ns=frame.stamp_ns, seq=self._seq, frame_seq=frame.seq,
                                 frame_id=frame.frame_id,
                                 latency_ms=max(0.0, (self._clock() - received_s) * 1000.0))
        self._tracks.put(track)
        return track


def run(rt: ServiceRuntime, following: Following, settings: AdapterSettings) -> None:
    """The service loop until SIGTERM/SIGINT."""
    with TrackerService(rt, following, settings) as service:
        rt.set_state("running", "waiting for a target")
        while not rt.stopping.is_set():
            service.poll()
