"""What re-id does while the tracker holds the person (mode idle, PL < 2), and when it needs a frame.

Two things, each now and then: the identity check (``services.reid.identity``) of the face on
the tracked box at PL 0, and the body's look refreshed (``services.reid.bodyreid``) while the
tracker is sure (PL 0 and learning). Between them a frame is of no use, so :meth:`IdleWork.needs_frame`
tells the service to skip it unread (``ReidSettings.skip_idle_frames``): at 30 fps that is most
frames. A refresh that falls due waits for the frame its track is about, so from then on every
frame is read and remembered until a track of one of them arrives (usually within two or three).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import numpy as np

from services.reid.backends import FacePipeline
from services.reid.bodyreid import BodyReid
from services.reid.bodyseg import depth_in_metres
from services.reid.faces import Face, detect_in
from services.reid.gallery import Gallery
from services.reid.identity import IdentityChecker, IdentityVerdict, LazyFace, nose_offset
from services.reid.settings import ReidSettings
from shared.schemas import RGBDFrame, TargetTrack


class IdleWork:
    """The identity check and the body refresh; :class:`services.reid.core.ReidCore` owns the state
    they read (gallery, body, the latest track) and passes it in."""

    def __init__(self, settings: ReidSettings, models: FacePipeline) -> None:
        self.settings = settings
        self.models = models
        self.identity = IdentityChecker(settings.identity, settings.match_threshold)
        self._body_saved_s = -math.inf

    def _track_for_check(self, track: TargetTrack | None, track_s: float, now_s: float) -> TargetTrack | None:
        """The track the identity check would judge now (PL 0 and fresh), else None."""
        if track is None or track.pl != 0 or now_s - track_s > self.settings.track_stale_s:
            return None
        return track

    def needs_frame(self, body: BodyReid, track: TargetTrack | None, track_s: float, now_s: float) -> bool:
        """Whether a frame now would be used: an identity check or a body refresh is due."""
        check = self._track_for_check(track, track_s, now_s) is not None and self.identity.is_due(now_s)
        return check or (self.settings.body.enabled and body.refresh_due(track, now_s))

    def check_identity(self, frame: RGBDFrame, gallery: Gallery, track: TargetTrack | None, track_s: float,
                       now_s: float) -> IdentityVerdict | None:
        """At PL 0, now and then: is the face on the tracked box hers? (None: no check, or no evidence)"""
        track = self._track_for_check(track, track_s, now_s)
        if track is None or not self.identity.due(now_s):
            return None
        box = (track.box.x, track.box.y, track.box.w, track.box.h)
        region = self.identity.region(box, frame.intrinsics.width, frame.intrinsics.height)
        faces = [] if region is None else detect_in(self.models, frame.rgb, region)

        def similarity(face: Face) -> float:
            return gallery.similarity(self.models.embed(frame.rgb, face))

        seen = [LazyFace(face.box, nose_offset(face.landmarks), partial(similarity, face))
                for face in faces if face.box[2] >= self.settings.identity.min_face_px]
        return self.identity.judge(track.track_id, box, seen)

    def refresh_body(self, frame: RGBDFrame, body: BodyReid, track: TargetTrack | None, now_s: float,
                     save: Callable[[], Gallery]) -> Gallery | None:
        """Measure the tracked person's look when due, on the frame her track is about; the gallery
        to store (``save()``) when the look changed and the last store is ``body_save_s`` old."""
        if not self.settings.body.enabled:
            return None
        body.remember(frame)
        if track is None or not body.refresh_due(track, now_s):
            return None
        # the track describes a frame the tracker had: usually one or two before the newest
        tracked = body.frame_of(track.frame_seq)
        if tracked is None:
            return None
        depth_m: np.ndarray | None = depth_in_metres(tracked.depth, tracked.intrinsics.depth_scale)
        changed = body.refresh(tracked, depth_m, track, now_s)
        if changed and now_s - self._body_saved_s >= self.settings.body_save_s:
            self._body_saved_s = now_s
            return save()
        return None
