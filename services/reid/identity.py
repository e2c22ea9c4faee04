"""The identity check while following (PL = 0): is the tracked box still the enrolled person?

Pure core (issue 19). Re-identification used to look only after a loss (PL = 2), so a look-alike
that took the box over at PL = 0 was followed for as long as the PSR held, though her face, seen
meanwhile, was not the enrolled one. Now re-id looks at a low rate while the tracker is sure
(``rate_hz``), more often while a second face is in view or the last check was not a
confirmation (``crowded_rate_hz``), and judges the face on the box:

* **confirmed** -- the face on the box matches the gallery (``match_threshold``);
* **failed** -- the face on the box is clearly someone else (below ``mismatch_similarity``): the
  tracker goes to PL 1 at once (stops, learns nothing);
* **mismatch** (confirmed) -- ``mismatch_checks`` failed checks in a row on the same track, or the
  enrolled face is in view *outside* the box while the face on the box is not hers: the tracker goes
  to PL 2 (re-identification takes over and re-targets it on her);
* no verdict -- no usable face on the box (she walks away from the camera: the usual case).
  A face between the two thresholds, or turned away from frontal (``max_nose_offset``), is no
  evidence either way.

"On the box": the face centre lies within the box's width and at most ``head_reach`` box heights
above its top, in its upper ``upper_share`` (the box is the upper body, the face at its top).
The body appearance and height are not part of the check yet (docs/reid.md).

Cost: faces are detected only in :meth:`IdentityChecker.region`, the box's head band widened by
``near_widths`` box widths on each side (where a second person near the box shows), not in the
whole frame; and a face is embedded only when the verdict needs its similarity
(:class:`LazyFace`): the face on the box first, the others only if that one fails. YuNet on the
whole 640x480 frame took ~29 ms of CPU, on a 189x234 head band ~4 ms; SFace ~27 ms a face.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field

Verdict = Literal["confirmed", "failed", "mismatch"]
BoxTuple = tuple[float, float, float, float]


class IdentitySettings(BaseModel):
    """When and how re-id checks the tracked person at PL 0."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(default=True, description="check the tracked box's face at PL 0 (issue 19)")
    rate_hz: float = Field(default=1.0, gt=0.0, description="checks per second while the tracker is sure and "
                           "alone with her (one face detection each: ~10-20 ms here)")
    crowded_rate_hz: float = Field(default=5.0, gt=0.0, description="checks per second while a second face is "
                                   "in view or the last check did not confirm her")
    mismatch_similarity: float = Field(
        default=0.25, gt=-1.0, lt=1.0,
        description="a face on the box below this cosine similarity is someone else (a failed check). Well "
        "under the match threshold (0.45; other people measured <= 0.42, turned faces of hers fall "
        "between): a face of hers seen badly must not stop the robot")
    mismatch_checks: int = Field(default=2, ge=1, description="failed checks in a row on one track that confirm "
                                 "the mismatch (PL 2)")
    max_nose_offset: float = Field(
        default=0.3, gt=0.0,
        description="only a face whose nose tip lies within this many eye distances of the eyes' midpoint (about "
        "frontal) can fail the check. Her own near-profile scored 0.07-0.19 in distractor seed 1 (nose 1.2-1.8 "
        "eye distances off) and stopped the robot 1.4 s; her frontal face there: 0.87-0.88, nose 0.05-0.06 off. "
        "0.5 until session 11: her three-quarter profile at 0.6-0.7 m (indoor_route seed 2, turn_and_fast seed 3; "
        "nose 0.51-0.58 off in the frames around the check) scored 0.23 and failed it, and in indoor_route she was "
        "lost for good; the simulated frontal faces at enrolment lie at 0.00-0.07 in every scenario")
    min_face_px: float = Field(default=20.0, gt=0.0, description="narrower faces are ignored (as in the search)")
    head_reach: float = Field(default=0.3, ge=0.0, description="a face centre may lie this many box heights above "
                              "the box top and still be on the box")
    upper_share: float = Field(default=0.5, gt=0.0, le=1.0, description="... or in this upper share of the box")
    near_widths: float = Field(
        default=0.5, ge=0.0,
        description="faces are detected only in the box's head band (head_reach above its top to upper_share "
        "down) widened by this many box widths on each side, where a second person near the box shows; a face "
        "farther away neither raises the rate nor counts as hers elsewhere (issue 18: the whole-frame check "
        "took re-id at PL 0 to 3.5-9 % of a core in lab.reid.bodybench, the goal is < 5 %)")
    whole_frame: bool = Field(default=False, description="detect in the whole frame instead (the check before "
                              "issue 18's cost work: every face in view raises the rate)")
    region_margin: float = Field(
        default=0.1, ge=0.0,
        description="box heights added around that band on every side, so that a face whose centre lies on its "
        "edge is whole in it (faces on simulated boxes measured ~0.17 box heights tall)")


class JudgedFace(Protocol):
    """A detected face as the judge sees it (:class:`LazyFace`; tests give plain records)."""

    @property
    def box(self) -> BoxTuple: ...

    @property
    def similarity(self) -> float: ...

    @property
    def nose_offset(self) -> float: ...


class LazyFace:
    """A detected face whose similarity to the gallery is computed (one SFace run, ~27 ms of CPU) only
    when the judge first asks for it: the faces the verdict does not need are never embedded."""

    def __init__(self, box: BoxTuple, nose_offset: float, similarity: Callable[[], float]) -> None:
        self.box = box
        self.nose_offset = nose_offset
        self._similarity = similarity

    @cached_property
    def similarity(self) -> float:
        return self._similarity()

    @property
    def embedded(self) -> bool:
        return "similarity" in self.__dict__


def nose_offset(landmarks: ArrayLike) -> float:
    """How far the nose tip (YuNet landmark 2) is from the midpoint of the eyes (0, 1), in eye
    distances: ~0 for a frontal face, > 1 for a near-profile (whose embedding is unreliable)."""
    points = np.asarray(landmarks, dtype=np.float64)
    rx, lx, nx = float(points[0, 0]), float(points[1, 0]), float(points[2, 0])
    return abs(nx - (rx + lx) / 2.0) / max(abs(lx - rx), 1e-3)


@dataclass(frozen=True)
class IdentityVerdict:
    verdict: Verdict
    track_id: int
    similarity: float
    detail: str


class IdentityChecker:
    """Schedules the checks and judges them; :meth:`reset` on a new enrolment."""

    def __init__(self, settings: IdentitySettings, match_threshold: float) -> None:
        self.settings = settings
        self.match_threshold = match_threshold
        self.reset()

    def reset(self) -> None:
        self._next_s = self._last_s = float("-inf")
        self._crowded = False
        self._failed_run = 0
        self._track_id = -1

    def is_due(self, now_s: float) -> bool:
        """Whether a check is due now (a question only: :meth:`due` schedules the next)."""
        return self.settings.enabled and now_s >= self._next_s

    def due(self, now_s: float) -> bool:
        """True when a check is due now (then it is counted as done: the next one is scheduled)."""
        if not self.settings.enabled or now_s < self._next_s:
            return False
        rate = self.settings.crowded_rate_hz if self._crowded else self.settings.rate_hz
        self._last_s, self._next_s = now_s, now_s + 1.0 / rate
        return True

    def _set_crowded(self, crowded: bool) -> None:
        """A second face or an unconfirmed one: the next check comes at the crowded rate."""
        self._crowded = crowded
        if crowded:
            self._next_s = min(self._next_s, self._last_s + 1.0 / self.settings.crowded_rate_hz)

    def on_box(self, face: JudgedFace, box: BoxTuple) -> bool:
        x, y, w, h = box
        fx, fy, fw, fh = face.box
        cx, cy = fx + fw / 2.0, fy + fh / 2.0
        s = self.settings
        return x <= cx <= x + w and y - s.head_reach * h <= cy <= y + s.upper_share * h

    def region(self, box: BoxTuple, width: int, height: int) -> tuple[int, int, int, int] | None:
        """Where faces are detected for a check of ``box`` in a ``width`` x ``height`` image: (x0, y0,
        x1, y1) in pixels, clipped to the image; None when too little of it is left to hold a usable face."""
        s = self.settings
        if s.whole_frame:
            return (0, 0, width, height)
        x, y, w, h = box
        side, margin = s.near_widths * w + s.region_margin * h, s.region_margin * h
        x0, x1 = max(0, math.floor(x - side)), min(width, math.ceil(x + w + side))
        y0 = max(0, math.floor(y - (s.head_reach * h + margin)))
        y1 = min(height, math.ceil(y + s.upper_share * h + margin))
        if x1 - x0 < s.min_face_px or y1 - y0 < s.min_face_px:
            return None
        return (x0, y0, x1, y1)

    def judge(self, track_id: int, box: BoxTuple, faces: Sequence[JudgedFace]) -> IdentityVerdict | None:
        """The verdict on the tracked ``box`` given the faces detected in its frame (None: no evidence).
        Similarities are read only as the verdict needs them: the face on the box, then, if it fails,
        the others (to find hers elsewhere)."""
        s = self.settings
        if track_id != self._track_id:
            self._track_id, self._failed_run = track_id, 0
        usable = [f for f in faces if f.box[2] >= s.min_face_px]
        on_box = [f for f in usable if self.on_box(f, box)]
        self._set_crowded(len(usable) > 1)
        if not on_box:
            return None
        face = max(on_box, key=lambda f: f.box[2])   # the nearest (largest) face on the box
        if face.similarity >= self.match_threshold:
            self._failed_run = 0
            return IdentityVerdict("confirmed", track_id, face.similarity, "the face on the box is hers")
        self._set_crowded(True)
        if face.similarity >= s.mismatch_similarity or face.nose_offset > s.max_nose_offset:
            return None   # a face of hers seen badly (turned, small), or not: no evidence either way
        self._failed_run += 1
        elsewhere = [f for f in usable if not self.on_box(f, box) and f.similarity >= self.match_threshold]
        if elsewhere:
            best = max(elsewhere, key=lambda f: f.similarity)
            return IdentityVerdict("mismatch", track_id, face.similarity,
                                   f"the face on the box is not hers ({face.similarity:.2f}) and hers is at "
                                   f"{tuple(round(v) for v in best.box)} ({best.similarity:.2f})")
        if self._failed_run >= s.mismatch_checks:
            return IdentityVerdict("mismatch", track_id, face.similarity,
                                   f"the face on the box is not hers in {self._failed_run} checks in a row "
                                   f"({face.similarity:.2f})")
        return IdentityVerdict("failed", track_id, face.similarity,
                               f"the face on the box is not hers ({face.similarity:.2f})")
