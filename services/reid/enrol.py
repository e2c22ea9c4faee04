"""Enrolment: choose the target's face, follow it over frames, keep a diverse set of embeddings."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from services.reid.bodyseg import BoxTuple, face_depth
from services.reid.faces import Face
from services.reid.gallery import add_diverse
from services.reid.settings import ReidSettings
from shared.boxes import iou_xywh

LOG = logging.getLogger(__name__)


def _depth_ok(face: Face, depth_m: np.ndarray | None, settings: ReidSettings) -> bool:
    """Without a depth image depth is no criterion; with one the face needs a depth in range."""
    if depth_m is None:
        return True
    depth = face_depth(depth_m, face.box, settings.segmentation.face_depth_inner)
    return depth is not None and settings.min_depth_m <= depth <= settings.max_depth_m


def choose_target(faces: Sequence[Face], image_size: tuple[int, int],
                  depth_m: np.ndarray | None, settings: ReidSettings,
                  operator_box: BoxTuple | None = None) -> Face | None:
    """The face to enrol: inside the operator's box, else the largest face near the centre.

    With an operator box, only faces whose centre lies inside it qualify and the largest wins.
    Otherwise each face scores ``width * (1 - centre_weight * d / (diagonal / 2))`` where ``d`` is
    its distance to the image centre; faces with no valid depth in range are excluded.
    """
    width, height = image_size
    usable = [f for f in faces if f.box[2] >= settings.min_face_px and _depth_ok(f, depth_m, settings)]
    if operator_box is not None:
        ox, oy, ow, oh = operator_box
        inside = [f for f in usable
                  if ox <= f.center[0] <= ox + ow and oy <= f.center[1] <= oy + oh]
        return max(inside, key=lambda f: f.area, default=None)
    half_diagonal = 0.5 * float(np.hypot(width, height))

    def score(face: Face) -> float:
        distance = float(np.hypot(face.center[0] - width / 2.0, face.center[1] - height / 2.0))
        return face.box[2] * (1.0 - settings.centre_weight * distance / half_diagonal)

    best = max(usable, key=score, default=None)
    return best if best is not None and score(best) > 0 else None


def follow_target(faces: Sequence[Face], previous: BoxTuple) -> Face | None:
    """The face in this frame that continues the previous target box (overlap or proximity)."""
    def closeness(face: Face) -> float:
        px, py = previous[0] + previous[2] / 2.0, previous[1] + previous[3] / 2.0
        return float(np.hypot(face.center[0] - px, face.center[1] - py)) / previous[2]

    near = [f for f in faces if iou_xywh(f.box, previous) > 0.2 or closeness(f) < 0.75]
    return min(near, key=closeness, default=None)


class EnrolStatus(Enum):
    COLLECTING = "collecting"
    DONE = "done"
    FAILED = "failed"


@dataclass
class Enrolment:
    """One enrolment in progress; feed it each detection with :meth:`update`."""

    settings: ReidSettings
    started_s: float
    operator_box: BoxTuple | None = None

    def __post_init__(self) -> None:
        self.members: list[np.ndarray] = []
        self.samples = 0
        self.last_face: Face | None = None
        self.last_seen_s = self.started_s
        self.status = EnrolStatus.COLLECTING
        self.reason = ""

    def update(self, faces: Sequence[Face], embed: Callable[[Face], np.ndarray],
               image_size: tuple[int, int], depth_m: np.ndarray | None,
               now_s: float) -> EnrolStatus:
        """Take this frame's faces; returns the status after it."""
        if self.status is not EnrolStatus.COLLECTING:
            return self.status
        enough = self.samples >= self.settings.enrol_min_samples
        if now_s - self.started_s > self.settings.enrol_timeout_s:
            self.reason = (f"timed out after {self.settings.enrol_timeout_s:.0f} s with "
                           f"{self.samples}/{self.settings.enrol_samples} samples")
            self.status = EnrolStatus.DONE if enough else EnrolStatus.FAILED
            return self.status
        if self.last_face is None:
            face = choose_target(faces, image_size, depth_m, self.settings, self.operator_box)
        else:
            face = follow_target(faces, self.last_face.box)
            if face is not None and face.box[2] < self.settings.min_face_px:
                face = None
        if face is None:
            LOG.debug("enrolment: no target face among %d faces (%d samples so far)", len(faces),
                      self.samples)
            if now_s - self.last_seen_s > self.settings.enrol_lost_s:
                if enough:
                    self.reason = f"target lost after {self.samples} samples"
                    self.status = EnrolStatus.DONE
                elif self.last_face is not None:
                    # lost too early to use (e.g. a stall while the person moved): choose again
                    LOG.info("enrolment: target lost after %d samples; choosing again", self.samples)
                    self.members, self.samples, self.last_face = [], 0, None
            return self.status
        embedding = embed(face)
        if self.members and float(np.max(np.stack(self.members) @ embedding)) < (
                self.settings.enrol_consistency):
            LOG.info("enrolment: the followed face does not match the samples so far; skipped")
            return self.status
        self.last_face = face
        self.last_seen_s = now_s
        self.samples += 1
        add_diverse(self.members, embedding, self.settings.gallery_size,
                    self.settings.redundant_similarity)
        if self.samples >= self.settings.enrol_samples:
            self.status = EnrolStatus.DONE
        return self.status

    def embeddings(self) -> np.ndarray:
        return np.stack(self.members).astype(np.float32)
