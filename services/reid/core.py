"""The re-identification state machine, free of I/O: frames and tracks in, decisions out.

Modes, decided on every frame:

* enrolling — an enrolment is running (at start without a stored gallery, or on request);
  faces are detected at ``enrol_rate_hz``. When it completes the core emits the new gallery and
  the initial target (upper body of the enrolled face, for ``TargetInit``).
* searching — a gallery exists and the tracker's latest (fresh) ``TargetTrack`` says PL = 2, or
  no tracker target exists yet in this run after the gallery was loaded from disk (so a restart
  finds the person again; a tracker that reports within ``track_stale_s`` of re-id's start
  keeps its target), or a new tracker process came up (``on_tracker_restarted``). Faces are
  detected at ``search_rate_hz``; the best gallery match
  above ``match_threshold`` in ``consecutive_matches`` detections in a row emits a reacquisition
  (or the initial target when the tracker has none yet). Detections without any usable face
  (small or turned faces flicker in and out) neither count nor break the run; a face that does
  not match breaks it, and so do matches more than ``match_gap_s`` apart.
* verifying — the tracker left PL = 2 by itself (same ``track_id``, no re-id involved): for
  ``verify_after_recovery_s`` faces are searched as above; when the enrolled person is found,
  the run ends if the face lies inside the tracked box, otherwise the core emits a correction
  (published as ``TargetInit``, which the tracker accepts even at PL = 0, unlike
  ``Reacquired``): the PSR can recover on background or another person.
* idle — anything else (PL < 2): ``services.reid.idle``. The body's look is refreshed at
  ``body.refresh_hz`` while the tracker is sure (PL = 0, learning), and at PL 0 the identity
  check detects faces at a low rate, in the box's head band and beside it only, and judges the
  one on the box. In between, :meth:`ReidCore.needs_frame` is False: the service skips frames.

The searching and verifying steps are in ``services.reid.search`` (mixed into the core).

The body re-identifier works beside the face (``services.reid.bodyreid``): it is enrolled on the
frames of the face enrolment and searched at PL = 2 on the same detections. A face match wins;
when no face in view matches, a body match accepted by its margin rule reacquires as a face
match does (``Sighting.body_match`` carries the decision).
"""

from __future__ import annotations

import logging
import threading
import time
import uuid

import numpy as np

from services.reid.backends import FacePipeline
from services.reid.bodyembed import BodyEmbedder
from services.reid.bodyreid import BodyReid
from services.reid.bodyseg import BoxTuple, depth_in_metres
from services.reid.enrol import Enrolment, EnrolStatus
from services.reid.faces import Face
from services.reid.gallery import Gallery
from services.reid.idle import IdleWork
from services.reid.search import SearchSteps
from services.reid.settings import ReidSettings
from services.reid.steps import Mode, StepResult
from shared.schemas import RGBDFrame, TargetTrack

LOG = logging.getLogger(__name__)


class ReidCore(SearchSteps):
    """Feed :meth:`on_track` with every ``TargetTrack`` and :meth:`on_frame` with frames."""

    def __init__(self, settings: ReidSettings, models: FacePipeline,
                 gallery: Gallery | None, body_embedder: BodyEmbedder | None = None) -> None:
        self.settings = settings
        self.body_embedder = body_embedder   # the learned body embedding, when configured
        self.models = models
        self.gallery = gallery
        self.enrolment: Enrolment | None = None
        self._pending_enrol: tuple[BoxTuple | None] | None = None
        self._enrol_lock = threading.Lock()
        self._last_track: TargetTrack | None = None
        self._last_track_s = -np.inf
        self._next_detection_s = -np.inf
        self._streak = 0
        self._last_match_s = -np.inf
        self._awaiting_tracker_until = -np.inf
        self._verify_until = -np.inf
        self._tracker_has_target = False
        self._startup_until_s: float | None = None  # set on the first frame
        self._last_sample_frame: tuple[RGBDFrame, np.ndarray | None] | None = None
        stored_body = None if gallery is None else gallery.body_gallery(settings.body.match, settings.body.look)
        self.body = BodyReid(settings.body, settings.mount, stored_body, body_embedder)
        self.idle = IdleWork(settings, models)
        if gallery is None and settings.enrol_on_start:
            self._pending_enrol = (None,)

    # ---- inputs -----------------------------------------------------------------------------
    def request_enrol(self, box: BoxTuple | None) -> None:
        """Start a new enrolment at the next frame (callable from another thread)."""
        with self._enrol_lock:
            self._pending_enrol = (box,)

    def on_track(self, track: TargetTrack, now_s: float) -> None:
        previous = self._last_track
        self._last_track = track
        self._last_track_s = now_s
        self._tracker_has_target = True
        if previous is not None and previous.track_id != track.track_id:
            self._verify_until = -np.inf  # re-initialised (by us or the operator)
        elif previous is not None and previous.pl == 2 and track.pl < 2:
            # the same track left PL 2 by itself: check it is on the enrolled person
            self._verify_until = now_s + self.settings.verify_after_recovery_s
        if track.pl < 2:
            self._awaiting_tracker_until = -np.inf

    def on_tracker_restarted(self) -> None:
        """A new tracker process came up: it has no target. Search for the enrolled face now and
        send it the initial target (no wait for its silence to age, nor for an earlier hold)."""
        self._last_track = None
        self._last_track_s = -np.inf
        self._tracker_has_target = False
        self._awaiting_tracker_until = -np.inf
        self._verify_until = -np.inf
        self._next_detection_s = -np.inf
        self._streak = 0
        self._startup_until_s = -np.inf
        LOG.info("the tracker restarted: searching for the enrolled person to give it its target")

    def on_tracker_busy(self, now_s: float) -> None:
        """The tracker is in a long initialisation (its Health says so): no tracks meanwhile,
        and that is no reason to send it yet another target."""
        self._awaiting_tracker_until = max(self._awaiting_tracker_until, now_s + self.settings.reacquire_hold_s)

    # ---- state ------------------------------------------------------------------------------
    def mode(self, now_s: float) -> Mode:
        if self.enrolment is not None or self._pending_enrol is not None:
            return Mode.ENROLLING
        if self.gallery is None or now_s < self._awaiting_tracker_until:
            return Mode.IDLE
        if self._last_track is None and self._startup_until_s is not None and now_s < self._startup_until_s:
            # Just started (re-id restarted?): a running tracker reports within track_stale_s;
            # re-initialising it blindly would stop the robot for an initialisation.
            return Mode.IDLE
        track_fresh = now_s - self._last_track_s <= self.settings.track_stale_s
        if track_fresh and self._last_track is not None and self._last_track.pl == 2:
            return Mode.SEARCHING
        if not track_fresh:
            # A silent tracker has no target: it has not started yet, missed our TargetInit, or
            # died and was restarted. Acquire the person from the gallery and send a new init.
            self._tracker_has_target = False
            return Mode.SEARCHING
        if track_fresh and now_s < self._verify_until:
            return Mode.VERIFYING
        return Mode.IDLE

    def _due(self, now_s: float, rate_hz: float) -> bool:
        """Rate limit that keeps the average rate even when frames do not divide the period."""
        if now_s < self._next_detection_s:
            return False
        period = 1.0 / rate_hz
        late = now_s - self._next_detection_s > period
        self._next_detection_s = (now_s if late else self._next_detection_s) + period
        return True

    def needs_frame(self, now_s: float) -> bool:
        """Whether the next frame would be used; False only while idle with nothing due (a frame
        skipped then is not missed: the check and the refresh take the next one)."""
        if self.gallery is None or self._startup_until_s is None or self.mode(now_s) is not Mode.IDLE:
            return True
        return self.idle.needs_frame(self.body, self._last_track, self._last_track_s, now_s)

    # ---- frames -----------------------------------------------------------------------------
    def on_frame(self, frame: RGBDFrame, now_s: float | None = None) -> StepResult:
        now_s = time.monotonic() if now_s is None else now_s
        if self._startup_until_s is None:
            self._startup_until_s = now_s + self.settings.track_stale_s
        with self._enrol_lock:
            pending, self._pending_enrol = self._pending_enrol, None
        if pending is not None:
            (box,) = pending
            self.enrolment = Enrolment(self.settings, now_s, box)
            self.body = BodyReid(self.settings.body, self.settings.mount, None, self.body_embedder)  # a new person
            self._next_detection_s = -np.inf
            self._streak = 0
            LOG.info("enrolment started%s", f" in box {box}" if box else "")
        mode = self.mode(now_s)
        if mode is Mode.IDLE:
            self._streak = 0
            return self._idle_step(frame, now_s)
        rate = self.settings.enrol_rate_hz if mode is Mode.ENROLLING else self.settings.search_rate_hz
        if not self._due(now_s, rate):
            return StepResult(mode)
        faces = self.models.detect(frame.rgb)
        depth_m = depth_in_metres(frame.depth, frame.intrinsics.depth_scale)
        if mode is Mode.ENROLLING:
            return self._enrol_step(frame, faces, depth_m, now_s)
        return self._search_step(frame, faces, depth_m, now_s)

    def _size(self, frame: RGBDFrame) -> tuple[int, int]:
        return (frame.intrinsics.width, frame.intrinsics.height)

    def _enrol_step(self, frame: RGBDFrame, faces: list[Face], depth_m: np.ndarray | None,
                    now_s: float) -> StepResult:
        assert self.enrolment is not None
        samples_before = self.enrolment.samples
        status = self.enrolment.update(
            faces, lambda face: self.models.embed(frame.rgb, face), self._size(frame), depth_m,
            now_s,
        )
        if self.enrolment.samples > samples_before:
            self._last_sample_frame = (frame, depth_m)
            if self.settings.body.enabled and self.enrolment.last_face is not None:
                self.body.enrol(frame, depth_m, self.enrolment.last_face)
        if status is EnrolStatus.COLLECTING:
            return StepResult(Mode.ENROLLING, faces=faces)
        enrolment, self.enrolment = self.enrolment, None
        if status is EnrolStatus.FAILED:
            LOG.error("enrolment failed: %s", enrolment.reason)
            if self.gallery is None and self.settings.enrol_on_start:
                self.request_enrol(None)  # nobody enrolled yet: keep waiting for a person
            return StepResult(Mode.ENROLLING, enrol_failed=enrolment.reason, faces=faces)
        self.gallery = Gallery(
            person_id=uuid.uuid4().hex[:12], embeddings=enrolment.embeddings(),
            recognizer_sha256=self.models.recognizer_sha256, created_ns=frame.stamp_ns,
        )
        gallery = self._with_body()
        face = enrolment.last_face
        assert face is not None and self._last_sample_frame is not None
        # the box belongs to the frame of the last sample (the tracker starts on that frame)
        sample_frame, sample_depth = self._last_sample_frame
        self._last_sample_frame = None
        sighting = self._sighting(sample_frame, face, sample_depth, similarity=1.0)
        # The tracker is (re)started on this person now: do not search until it reports.
        self._tracker_has_target = True
        self._awaiting_tracker_until = now_s + self.settings.reacquire_hold_s
        LOG.info("enrolled person %s with %d embeddings from %d samples%s", gallery.person_id,
                 len(gallery), enrolment.samples,
                 f" (ended early: {enrolment.reason})" if enrolment.reason else "")
        return StepResult(Mode.ENROLLING, gallery=gallery, initial_target=sighting, faces=faces)

    # ---- the body ---------------------------------------------------------------------------
    def _with_body(self) -> Gallery:
        """The gallery with the body's current looks (what is stored and published)."""
        assert self.gallery is not None
        self.gallery = self.gallery.with_body(self.body.gallery)
        return self.gallery

    def _idle_step(self, frame: RGBDFrame, now_s: float) -> StepResult:
        """Idle: the body refresh and the identity check, when due (``services.reid.idle``)."""
        if self.gallery is None:
            return StepResult(Mode.IDLE)
        track, track_s = self._last_track, self._last_track_s
        gallery = self.idle.refresh_body(frame, self.body, track, now_s, self._with_body)
        result = StepResult(Mode.IDLE, gallery=gallery)
        result.identity = self.idle.check_identity(frame, self.gallery, track, track_s, now_s)
        if result.identity is not None:
            result.identity_frame_seq, result.identity_stamp_ns = frame.seq, frame.stamp_ns
        return result
