"""Every constant of the credibility evaluation (:mod:`services.tracker.credibility`), in one frozen model.

Each field's description says what it does and, where a default was changed on evidence, why
(the measurements: docs/credibility.md).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from services.tracker.credibility_motion import ConsistencySettings
from services.tracker.depth import DepthSettings

__all__ = ["CredibilitySettings"]


class CredibilitySettings(BaseModel):
    """Every constant of the credibility evaluation (justification: docs/credibility.md)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    warmup_frames: int = Field(
        default=10, ge=1, description="n of eq. (2): frames averaged plainly, all taken as credible"
    )
    w_min: float = Field(
        default=0.5, gt=0.0, lt=1.0,
        description="PSR < PSR_Aver*w_min is a low-credibility frame (and is kept out of PSR_Aver)",
    )
    w_max: float = Field(
        default=0.8, gt=0.0,
        description="PSR > PSR_Aver*w_max is a high-credibility frame (counts towards recovery)",
    )
    k_low: int = Field(default=2, ge=1, description="consecutive low frames needed for PL 0 -> 1")
    k_recover: int = Field(
        default=3, ge=1, description="consecutive high frames (depth agreeing) needed for PL >= 1 -> 0"
    )
    t_lost_s: float = Field(
        default=1.0, gt=0.0, description="seconds in PL = 1 (frame stamps) before PL = 2 (re-id)"
    )
    depth_jump_m: float = Field(
        default=0.5, gt=0.0,
        description="|depth - last credible depth| above this is a sharp change (PL 0 -> 1)",
    )
    k_jump: int = Field(
        default=3, ge=1,
        description="consecutive frames with a valid depth outside the walking allowance of the last "
        "credible one that give PL 0 -> 1 whatever the PSR (the box is on another surface)",
    )
    max_low_s: float = Field(
        default=1.5, gt=0.0,
        description="a low PSR at a steady depth is deformation only this long after the last "
        "high-credibility frame; past it a low frame gives PL 0 -> 1 (on the target, closed loop: "
        "at most 0.67 s; open-loop indoor_route followed the background at PL 0 for 8 s)",
    )
    target_speed_mps: float = Field(
        default=1.5, ge=0.0,
        description="walking speed bound: the depth tolerance (jump and recovery) grows by this "
        "much per second since the last credible depth, for at most t_lost_s",
    )

    frame_gap_is_lost: bool = Field(
        default=True,
        description="count a gap between frames longer than t_lost_s (the stream stopped: a router restart, "
        "a frozen camera) as time she was not seen: if the frames after it are not credible, PL 1 turns "
        "into PL 2 on the next frame instead of t_lost_s later. Issue 14: after a 5 s router outage the "
        "box was on the background at once and re-id waited 1 s more for PL 2 (SIGSTOP router: following "
        "again 3.16 s after the restart, of which 1.0 s this wait)",
    )
    freeze_aver_when_lost: bool = Field(
        default=True,
        description="leave PSR_Aver unchanged while PL >= 1. Eq. (2) alone would let the average "
        "decay towards the PSR of whatever the box sees while the target is gone, until that "
        "passes PSR_Aver*w_max and PL returns to 0 on the occluder (docs/credibility.md)",
    )
    recover_from_lost_on_psr: bool = Field(
        default=False,
        description="let PL 2 return to 0 on PSR and depth alone, as PL 1 does (the paper's "
        "literal rule). Off: after a long absence only re-identification (a face match, then "
        "a re-initialisation) ends PL 2, because the appearance model cannot tell the target from "
        "a look-alike; measured in the distractor scenario: 9.4 s following the look-alike with "
        "it on, 0 s with it off (docs/credibility.md)",
    )
    depth: DepthSettings = Field(
        default_factory=DepthSettings, description="how the target depth is read (range, region)"
    )
    consistency: ConsistencySettings = Field(
        default_factory=ConsistencySettings, description="her bearing and depth cannot jump (issue 19)"
    )

    @model_validator(mode="after")
    def _thresholds_ordered(self) -> CredibilitySettings:
        if self.w_max < self.w_min:
            raise ValueError(f"w_max ({self.w_max}) must be >= w_min ({self.w_min})")
        return self
