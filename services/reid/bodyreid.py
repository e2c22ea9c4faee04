"""Body re-identification beside the face: enrol, refresh at PL = 0, search at PL = 2.

* **enrol** — on the frames of the face enrolment, the person-shaped segment the enrolled face
  lies on is measured (anchors); anyone else in view raises the look-alike risk.
* **refresh** — while the tracker is sure (PL = 0 and it learned on that frame: the same rule as
  its high-confidence update), at ``refresh_hz``: the segment under the tracked box (and at its
  depth) is added to the gallery's recent looks; the other people in view raise the risk.
* **search** — at PL = 2, with the face search: every person-shaped segment is scored; a face
  seen on a segment that is clearly not the enrolled one vetoes it and raises the risk (the
  face overrides the body); :class:`services.reid.bodymatch.BodyMatcher` decides.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from services.reid.body import BodyLook, BodySettings, describe
from services.reid.bodyembed import BodyEmbedder, check_embedding_model, segment_box
from services.reid.bodymatch import BodyDecision, BodyGallery, BodyMatcher, MatchSettings
from services.reid.faces import Face
from services.reid.identity import nose_offset
from services.reid.people import BoxTuple, PeopleSettings, PersonSegment, find_people
from shared.geometry import CameraMount
from shared.schemas import RGBDFrame, TargetTrack

FRAME_HISTORY = 15
"""Frames kept for the refresh (0.5 s at 30 fps: the tracker answers within a few frames)."""


class BodyReidSettings(BaseModel):
    """The body re-identifier (weight-free: clothing colour, height, shoulders from depth)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(True, description="search for the body at PL = 2 as well as the face")
    refresh_hz: float = Field(1.0, gt=0, description="body looks measured per second while PL = 0 and learning")
    face_veto_below: float = Field(0.35, gt=-1, lt=1,
                                   description="a face on a candidate matching the gallery less than this "
                                               "vetoes the candidate (it is someone else)")
    face_veto_max_nose_offset: float = Field(
        0.5, gt=0.0,
        description="only a face about frontal (nose tip within this many eye distances of the eyes' midpoint, "
                    "as the identity check's max_nose_offset) can veto: her own near-profile scores low, and "
                    "its veto also set the look-alike risk to her own body's score (0.99 in the fault suite's "
                    "face_to_face after a router hang), so no body match could pass again")
    face_veto_min_px: float = Field(
        40.0, gt=0,
        description="only a face at least this wide (px) can veto: the search matches faces from 20 px "
                    "(min_face_px), but simulated faces of 20-27 px scored 0.38-0.65 against their own "
                    "gallery, and in the fault suite her own near-frontal face, a few metres off after a "
                    "router outage, vetoed her body and set the look-alike risk to its score (0.95-0.98) in "
                    "both whole runs of session 10, so no body match could pass again (about 2.5 m at the "
                    "Kinect's 525 px focal length for a 0.15 m face)")
    min_track_overlap: float = Field(0.5, gt=0, le=1,
                                     description="refresh: share of the segment's upper-body box inside the track box")
    max_track_depth_m: float = Field(0.4, gt=0, description="refresh: segment within this of the track's depth")
    embedding_dir: Path | None = Field(
        None, description="folder of the learned body embedding's OpenVINO IR files (embedding_model.xml/.bin, "
                          "from the Open Model Zoo); None = the weight-free descriptor alone")
    embedding_model: str = Field("person-reidentification-retail-0288",
                                 description="the body embedding model, by name (services.reid.bodyembed)")
    embedding_threads: int = Field(1, ge=1, description="OpenVINO CPU threads for the body embedding "
                                                        "(1: a crop is small, threads cost more than they save)")
    people: PeopleSettings = PeopleSettings()
    look: BodySettings = BodySettings()
    match: MatchSettings = MatchSettings()

    @field_validator("embedding_model")
    @classmethod
    def _known(cls, name: str) -> str:
        return check_embedding_model(name)


def _inside_share(box: BoxTuple, outer: tuple[float, float, float, float]) -> float:
    x, y, w, h = box
    ox, oy, ow, oh = outer
    iw = max(0.0, min(x + w, ox + ow) - max(x, ox))
    ih = max(0.0, min(y + h, oy + oh) - max(y, oy))
    return iw * ih / max(w * h, 1e-9)


def _on_head(face: Face, segment: PersonSegment) -> bool:
    cx, cy = face.center
    x, y, w, h = segment.head_box
    return x - 0.25 * w <= cx <= x + 1.25 * w and y - 0.25 * h <= cy <= y + 1.25 * h


class BodyReid:
    """The body side of re-id; :class:`services.reid.core.ReidCore` drives it."""

    def __init__(self, settings: BodyReidSettings, mount: CameraMount, gallery: BodyGallery | None = None,
                 embedder: BodyEmbedder | None = None) -> None:
        self.settings = settings
        self.mount = mount
        self.embedder = embedder
        self.gallery = gallery or BodyGallery(settings.match, settings.look)
        self.matcher = BodyMatcher(settings.match)
        self._next_refresh_s = -math.inf
        self.last_decision: BodyDecision | None = None
        self._recent: deque[RGBDFrame] = deque(maxlen=FRAME_HISTORY)

    def remember(self, frame: RGBDFrame) -> None:
        """Keep the newest frames: a refresh measures the frame the tracker's track is about."""
        self._recent.append(frame)

    def frame_of(self, seq: int) -> RGBDFrame | None:
        return next((f for f in reversed(self._recent) if f.seq == seq), None)

    def segments(self, frame: RGBDFrame, depth_m: np.ndarray | None) -> list[PersonSegment]:
        if depth_m is None:
            return []
        return find_people(depth_m, frame.rgb, frame.intrinsics, self.mount, self.settings.people)

    def look(self, frame: RGBDFrame, segment: PersonSegment) -> BodyLook:
        """The segment's look, with its learned embedding when one is configured."""
        look = describe(segment, self.settings.look)
        if self.embedder is None:
            return look
        box = segment_box(segment, frame.intrinsics.width, frame.intrinsics.height)
        return replace(look, embedding=self.embedder.embed(frame.rgb, box))

    def _note_others(self, frame: RGBDFrame, others: list[PersonSegment]) -> None:
        if len(self.gallery):
            for other in others:
                self.gallery.note_other(self.gallery.score(self.look(frame, other)))

    def enrol(self, frame: RGBDFrame, depth_m: np.ndarray | None, face: Face) -> bool:
        """Measure the body the enrolled face is on (an anchor); True if one was found."""
        segments = self.segments(frame, depth_m)
        mine = [s for s in segments if _on_head(face, s)]
        if len(mine) != 1:
            return False
        self.gallery.add(self.look(frame, mine[0]), anchor=True)
        self._note_others(frame, [s for s in segments if s is not mine[0]])
        return True

    def refresh_due(self, track: TargetTrack | None, now_s: float) -> bool:
        return (self.settings.enabled and track is not None and track.pl == 0 and track.learned
                and len(self.gallery) > 0 and now_s >= self._next_refresh_s)

    def refresh(self, frame: RGBDFrame, depth_m: np.ndarray | None, track: TargetTrack, now_s: float) -> bool:
        """Add the tracked person's look (PL = 0, learning); True if the gallery changed.

        The next refresh is due a period after this one fell due (not after now): re-id reads
        frames only once a refresh is due, so it comes when a track about one of them arrives,
        a few frames late, and that lag must not slow the rate."""
        period = 1.0 / self.settings.refresh_hz
        late = now_s - self._next_refresh_s > period
        self._next_refresh_s = (now_s if late else self._next_refresh_s) + period
        if frame.seq != track.frame_seq:
            return False     # the track is about another frame: its box may not be where she is now
        box = (track.box.x, track.box.y, track.box.w, track.box.h)
        segments = self.segments(frame, depth_m)
        mine = [s for s in segments if _inside_share(s.box, box) >= self.settings.min_track_overlap
                and (track.depth_m <= 0 or abs(s.distance_m - track.depth_m) <= self.settings.max_track_depth_m)]
        if len(mine) != 1:
            return False     # nobody, or two people under the box: learn nothing
        self.gallery.add(self.look(frame, mine[0]), anchor=False)
        self._note_others(frame, [s for s in segments if s is not mine[0]])
        return True

    def _vetoes(self, face: Face, similarity: float, segment: PersonSegment) -> bool:
        """A face on the segment's head that is clearly not hers: low similarity, about frontal and
        large enough for that verdict to hold (a veto also raises the look-alike risk for good)."""
        s = self.settings
        return (similarity < s.face_veto_below and face.box[2] >= s.face_veto_min_px and _on_head(face, segment)
                and nose_offset(face.landmarks) <= s.face_veto_max_nose_offset)

    def search(self, frame: RGBDFrame, depth_m: np.ndarray | None, faces: list[tuple[Face, float]],
               now_s: float) -> BodyDecision:
        """One search at PL = 2; ``faces``: usable faces seen with their gallery similarity."""
        candidates = []
        for segment in self.segments(frame, depth_m):
            score = self.gallery.score(self.look(frame, segment))
            vetoed = any(self._vetoes(face, sim, segment) for face, sim in faces)
            if vetoed:
                self.gallery.note_other(score)
            candidates.append((segment, score, vetoed))
        decision = self.matcher.decide(candidates, self.gallery.risk, now_s)
        self.last_decision = decision
        return decision
