"""The searching and verifying steps of :class:`services.reid.core.ReidCore` (see its modes): the
faces in view scored against the gallery, then the body when no face matches, and what a match
sends the tracker (the initial target, a reacquisition or a correction)."""

from __future__ import annotations

import logging

import numpy as np

from services.reid.backends import FacePipeline
from services.reid.bodymatch import BodyDecision
from services.reid.bodyreid import BodyReid
from services.reid.bodyseg import UpperBody, segment_upper_body
from services.reid.faces import Face
from services.reid.gallery import Gallery
from services.reid.settings import ReidSettings
from services.reid.steps import Mode, Sighting, StepResult
from shared.schemas import RGBDFrame, TargetTrack

LOG = logging.getLogger("services.reid.core")


class SearchSteps:
    """Mixed into ``ReidCore``, which owns (and sets up) the state these steps read and change."""

    settings: ReidSettings
    models: FacePipeline
    gallery: Gallery | None
    body: BodyReid
    _last_track: TargetTrack | None
    _streak: int
    _last_match_s: float
    _verify_until: float
    _awaiting_tracker_until: float
    _tracker_has_target: bool

    def _search_step(self, frame: RGBDFrame, faces: list[Face], depth_m: np.ndarray | None,
                     now_s: float) -> StepResult:
        assert self.gallery is not None
        usable = [f for f in faces if f.box[2] >= self.settings.min_face_px]
        scored = [(face, self._similarity(frame.rgb, face)) for face in usable]
        best_face, best_score = max(scored, key=lambda fs: fs[1], default=(None, -1.0))
        LOG.debug("frame %d: %d faces, best similarity %.3f (streak %d)", frame.seq, len(usable),
                  best_score, self._streak)
        mode = Mode.VERIFYING if now_s < self._verify_until else Mode.SEARCHING
        if best_face is None or best_score < self.settings.match_threshold:
            if best_face is not None:
                self._streak = 0  # someone else, or not clearly the person: start again
            # no face in view matches: the body may tell (a face on a candidate can veto it)
            if mode is Mode.SEARCHING and self.settings.body.enabled and len(self.body.gallery):
                return self._body_search(frame, depth_m, scored, faces, now_s)
            return StepResult(mode, faces=faces)
        self.body.matcher.reset()   # the face is in view and matches: it decides
        if now_s - self._last_match_s > self.settings.match_gap_s:
            self._streak = 0  # matches too far apart do not count as consecutive
        self._last_match_s = now_s
        self._streak += 1
        if self._streak < self.settings.consecutive_matches:
            return StepResult(mode, faces=faces)
        self._streak = 0
        if mode is Mode.VERIFYING:
            return self._verify(frame, best_face, depth_m, best_score, now_s)
        LOG.info("reacquired the enrolled person (similarity %.2f)" if self._tracker_has_target
                 else "found the enrolled person (similarity %.2f): initial target", best_score)
        return self._found(self._sighting(frame, best_face, depth_m, best_score), faces, now_s)

    def _verify(self, frame: RGBDFrame, face: Face, depth_m: np.ndarray | None, score: float,
                now_s: float) -> StepResult:
        """The enrolled face is in view after a self-recovery: is the tracker on it?"""
        self._verify_until = -np.inf
        assert self._last_track is not None
        box = self._last_track.box
        cx, cy = face.center
        if box.x <= cx <= box.x + box.w and box.y <= cy <= box.y + box.h:
            LOG.info("the tracker recovered onto the enrolled person (similarity %.2f)", score)
            return StepResult(Mode.VERIFYING)
        LOG.warning("the tracker recovered onto something else; the enrolled person is at %s "
                    "(similarity %.2f): re-initialising", face.box, score)
        self._awaiting_tracker_until = now_s + self.settings.reacquire_hold_s
        return StepResult(Mode.VERIFYING, correction=self._sighting(frame, face, depth_m, score))

    def _similarity(self, rgb: np.ndarray, face: Face) -> float:
        assert self.gallery is not None
        return self.gallery.similarity(self.models.embed(rgb, face))

    def _body_search(self, frame: RGBDFrame, depth_m: np.ndarray | None, scored: list[tuple[Face, float]],
                     faces: list[Face], now_s: float) -> StepResult:
        decision = self.body.search(frame, depth_m, scored, now_s)
        LOG.debug("frame %d: %s", frame.seq, decision.summary())
        if not decision.accepted or decision.segment is None:
            return StepResult(Mode.SEARCHING, faces=faces, body_decision=decision)
        segment = decision.segment
        sighting = Sighting(frame.seq, frame.stamp_ns, UpperBody(segment.box, True, segment.distance_m),
                            segment.head_box, decision.score, decision)
        LOG.info("found the enrolled person by her body: %s", decision.summary())
        return self._found(sighting, faces, now_s, decision)

    def _found(self, sighting: Sighting, faces: list[Face], now_s: float,
               decision: BodyDecision | None = None) -> StepResult:
        """The search found her: the initial target if the tracker has none, else a reacquisition."""
        self._awaiting_tracker_until = now_s + self.settings.reacquire_hold_s
        if not self._tracker_has_target:
            self._tracker_has_target = True
            return StepResult(Mode.SEARCHING, initial_target=sighting, faces=faces, body_decision=decision)
        return StepResult(Mode.SEARCHING, reacquired=sighting, faces=faces, body_decision=decision)

    def _sighting(self, frame: RGBDFrame, face: Face, depth_m: np.ndarray | None,
                  similarity: float) -> Sighting:
        size = (frame.intrinsics.width, frame.intrinsics.height)
        body = segment_upper_body(depth_m, face.box, size, self.settings.segmentation)
        return Sighting(frame.seq, frame.stamp_ns, body, face.box, float(similarity))
