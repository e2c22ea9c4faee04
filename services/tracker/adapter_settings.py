"""How the tracker's bus adapter (:mod:`services.tracker.service`) starts and feeds the tracker."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.tracker.following import BoxXYWH
from shared.frame_gate import FrameLimits
from shared.freshness import FreshnessSettings
from shared.plausibility import BoxLimits

__all__ = ["AdapterSettings"]


class AdapterSettings(BaseModel):
    """How the adapter starts and feeds the tracker."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    init_box: BoxXYWH | None = Field(
        default=None, description="start on the first frame with this 0-based (x, y, w, h) box")
    init_from_groundtruth: bool = Field(
        default=False, description="start from the first GroundTruth box on keys.ground_truth")
    frame_history: int = Field(
        default=30, ge=1, description="processed frames kept so an init starts on its own frame")
    init_wait_s: float = Field(
        default=1.0, ge=0.0, description="how long an init waits for its frame before using the newest")
    poll_timeout_s: float = Field(default=0.1, gt=0.0, description="wait for a frame per loop turn")
    boxes: BoxLimits = Field(default_factory=BoxLimits, description="what an init box must satisfy")
    frames: FrameLimits = Field(default_factory=FrameLimits, description="what a frame must satisfy")
    freshness: FreshnessSettings = Field(default_factory=lambda: FreshnessSettings(max_age_s=1.0),
                                         description="frames older than max_age_s (capture stamp) are skipped")
    init_track_max_age_s: float = Field(
        default=0.3, gt=0.0, description="live (not lockstep): a frame whose track an initialisation made older "
        "than this (host time since it was read) is not answered when a newer frame came meanwhile (counted "
        "dropped; the newest is tracked next): motion refuses tracks older than its stale_after_s (0.3 s), and "
        "took a first track 1.5 s old as fresh, as its clock's reference (after a 2.5 s initialisation it then "
        "refused 3 s of tracks as stamped ahead), s")
    lockstep: bool = Field(
        default=False, description="the frame source waits for this tracker's track of each frame (a simulator "
        "in lockstep): no frame is judged stale by host time (at load 18 a frame that had waited 1.4 s for "
        "a slow initialisation was skipped, and two runs of one seed parted there)")

    @model_validator(mode="after")
    def _one_start(self) -> AdapterSettings:
        if self.init_box is not None and self.init_from_groundtruth:
            raise ValueError("give either init_box or init_from_groundtruth, not both")
        if self.init_box is not None and (self.init_box[2] <= 0 or self.init_box[3] <= 0):
            raise ValueError(f"init_box width and height must be positive, got {self.init_box}")
        return self
