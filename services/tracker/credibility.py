"""Credibility of a tracking result: PSR, the adaptive PSR_Aver and the Person-Lost state PL.

Pure core (no I/O) of Han & Peng, *Human-Following of Mobile Robots Based on Object Tracking and
Depth Vision*, section III-B:

- eqs. (1)-(3), the PSR and PSR_Aver: :mod:`services.tracker.psr` (by default PSR_Aver also
  skips every frame while PL >= 1, so the average does not learn what "lost" looks like);
- Fig. 4 :class:`Credibility` -- PL 0 (credible) / 1 (not credible: stop, don't learn) /
  2 (lost for longer than ``t_lost_s``: re-identification);
- its constants: :class:`services.tracker.credibility_settings.CredibilitySettings`.

Depth is passed per frame in metres: a value >= 0 is a valid target depth, -1 means the source has
depth but it is invalid for the target (no valid pixels, out of range), ``None`` means the source
has no depth at all (RGB-only: OTB sequences, webcams). With ``None`` the depth conditions of the
state machine are dropped: PL leaves 0 on PSR alone and returns to 0 on PSR alone.

For PL 0 -> 1 "the depth jumps" is an event since the last credible depth, not a property of the
current frame: once a frame after the reference has shown a jump (or, on a low frame, an invalid
depth), the suspicion holds until a credible frame refreshes the reference. A box that slides off the target
shows the jump on the frame the occluder covers it and then, on the occluder, a depth that changes
smoothly again. A reference older than ``t_lost_s`` cannot vouch for any depth either.

Beyond the paper, a valid depth that stays jumped for ``k_jump`` frames in a row gives PL 1 whatever
the PSR: a person cannot be there, so the box is on another surface. A look-alike or a textured
background can keep the PSR from ever falling low, and the paper's rule (low PSR *and* a jump) then
never fires (docs/credibility.md, finding 11). A jumped depth never becomes the reference while PL = 0.
Nor does a low PSR at a steady depth stay deformation for ever: ``max_low_s`` after the last
high-credibility frame, a low frame gives PL 1.

A gap between frames longer than ``t_lost_s`` (the stream stopped: a router restart, a frozen
camera) is time she was not seen: when the frames after it are not credible, PL 2 follows on the
next frame rather than ``t_lost_s`` later (``frame_gap_is_lost``, issue 14).

Motion consistency (``services.tracker.credibility_motion``, issue 19): given a ``Sighting`` of
the frame (bearing and depth of the box, the share of it a nearer surface covers), a sighting
that a constant-velocity prediction of her bearing and depth cannot explain gives PL 1 at once,
and a suspicious one (something nearer overlapping the box) is marked so the tracker does not
learn it.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from services.tracker.credibility_motion import MotionConsistency, Sighting
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.depth import INVALID_DEPTH
from services.tracker.psr import update_psr_aver
from shared.schemas import PersonLost

__all__ = ["INVALID_DEPTH", "Assessment", "Credibility", "Sighting"]


class Assessment(BaseModel):
    """The credibility verdict on one frame."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    psr: float = Field(description="eq. (1) of this frame")
    psr_aver: float = Field(description="eq. (2) after folding this frame in")
    pl: PersonLost = Field(description="Person-Lost state after this frame")
    low: bool = Field(description="PSR < PSR_Aver*w_min (average before this frame)")
    high: bool = Field(description="PSR > PSR_Aver*w_max (average before this frame)")
    depth_suspect: bool = Field(description="depth invalid or jumped (always True without depth)")
    depth_jumped: bool = Field(description="a valid depth outside the walking allowance of the last credible one")
    previous_pl: PersonLost = Field(description="PL before this frame")
    inconsistent: bool = Field(default=False, description="the sighting failed the motion-consistency test")
    suspicious: bool = Field(default=False, description="a nearer surface overlaps the box: do not learn")
    reason: str = Field(default="", description="which rule changed PL on this frame, with its values "
                        "(empty when PL did not change): what the tracker logs, to trace a loss")

    @property
    def changed(self) -> bool:
        return self.pl != self.previous_pl


class Credibility:
    """The Fig. 4 state machine, fed one frame at a time (see the module docstring)."""

    def __init__(self, settings: CredibilitySettings) -> None:
        self.settings = settings
        self.consistency = MotionConsistency(settings.consistency)
        self.reset()

    def reset(self) -> None:
        """Forget everything: a new (re-)initialisation starts a new warm-up in PL = 0."""
        self.consistency.reset()
        self.pl: PersonLost = 0
        self.psr_aver = 0.0
        self.n_seen = 0
        self._low_run = 0
        self._high_run = 0
        self._lost_since_s = 0.0
        self._ref_depth_m: float | None = None
        self._ref_stamp_s = 0.0
        self._agreed_stamp_s = 0.0
        self._jumped_since_ref = False
        self._jump_run = 0
        self._locked_stamp_s = -math.inf
        self._last_stamp_s: float | None = None
        self._unseen_since_s: float | None = None   # the last frame before a gap > t_lost_s

    @property
    def reference_depth_m(self) -> float | None:
        """The last credible valid depth (what jumps and recoveries are compared with)."""
        return self._ref_depth_m

    def _depth_tolerance(self, stamp_s: float) -> float:
        """How far the depth may be from the last credible one without it being a jump.

        The walking allowance stops growing after ``t_lost_s``: past that, re-identification
        (not a depth that happens to be in reach) decides whether the person is back.
        """
        elapsed = min(max(0.0, stamp_s - self._ref_stamp_s), self.settings.t_lost_s)
        return self.settings.depth_jump_m + self.settings.target_speed_mps * elapsed

    def _depth_agrees(self, depth_m: float | None, stamp_s: float) -> bool:
        if depth_m is None:
            return True  # RGB-only: the depth condition is dropped
        if not _valid(depth_m):
            return False
        if self._ref_depth_m is None:
            return True
        return abs(depth_m - self._ref_depth_m) <= self._depth_tolerance(stamp_s)

    def _depth_suspect(self, depth_m: float | None, agrees: bool, stamp_s: float) -> bool:
        """Depth invalid or jumped on this frame (``agrees`` is :meth:`_depth_agrees` of it), or a
        stale reference that cannot vouch for it; always True without depth (the condition is
        dropped).

        Stale: no valid depth has agreed with the reference for more than ``t_lost_s`` (e.g. the
        person was beyond the sensor's range), so the walking allowance reaches whatever the box
        lands on. A steady depth through a long PSR dip (deformation) keeps the reference fresh.
        """
        if depth_m is None or not agrees:
            return True
        return self._ref_depth_m is not None and stamp_s - self._agreed_stamp_s > self.settings.t_lost_s

    def _set_reference(self, depth_m: float, stamp_s: float) -> None:
        self._ref_depth_m, self._ref_stamp_s = depth_m, stamp_s
        self._agreed_stamp_s = stamp_s
        self._jumped_since_ref = False

    def identity_failed(self, confirmed: bool, stamp_s: float) -> PersonLost:
        """Re-id's identity check says the box is not the enrolled person (issue 19): PL 1 at once,
        or PL 2 when the mismatch is ``confirmed`` (re-identification takes over). Learning stops
        with PL 0. A check of a track that is already lost changes nothing but 1 -> 2."""
        target: PersonLost = 2 if confirmed else 1
        if self.pl == 0:
            self.consistency.reset()
            self._lost_since_s = stamp_s
            self._high_run = 0
        if target > self.pl:
            self.pl = target
        return self.pl

    def update(self, psr_value: float, depth_m: float | None, stamp_s: float,
               sighting: Sighting | None = None) -> Assessment:
        """Fold in one frame: its PSR, target depth (m, -1 invalid, None no depth) and time (s);
        ``sighting``: where the box puts her, for the motion-consistency test (None: no test)."""
        s = self.settings
        inconsistent = suspicious = False
        if sighting is not None and s.consistency.enabled and self.pl == 0:
            verdict = self.consistency.check(sighting, stamp_s)
            inconsistent, suspicious = not verdict.consistent, verdict.suspicious
        previous, reason = self.pl, ""
        if s.frame_gap_is_lost and self._last_stamp_s is not None and stamp_s - self._last_stamp_s > s.t_lost_s:
            self._unseen_since_s = self._last_stamp_s if self._unseen_since_s is None else self._unseen_since_s
        self._last_stamp_s = stamp_s
        warming = self.n_seen < s.warmup_frames
        low = not warming and psr_value < self.psr_aver * s.w_min
        high = not warming and psr_value > self.psr_aver * s.w_max
        agrees = self._depth_agrees(depth_m, stamp_s)
        suspect = self._depth_suspect(depth_m, agrees, stamp_s)
        jumped = depth_m is not None and _valid(depth_m) and not agrees
        if depth_m is not None and suspect and (low or _valid(depth_m)):
            # an invalid depth on a frame whose PSR is fine (person beyond the range) is no event;
            # if it lasts, the reference goes stale and the stale rule takes over
            self._jumped_since_ref = True
        if depth_m is not None and agrees:
            self._agreed_stamp_s = stamp_s
        if self.pl == 0 or not s.freeze_aver_when_lost:
            self.psr_aver = update_psr_aver(self.psr_aver, psr_value, self.n_seen, s)
        self.n_seen += 1

        if self.pl == 0:
            self._low_run = self._low_run + 1 if low else 0
            self._jump_run = self._jump_run + 1 if jumped and not warming else 0
            if warming or (high and not jumped):
                self._locked_stamp_s = stamp_s
                self._unseen_since_s = None
            paper_rule = self._low_run >= s.k_low and (suspect or self._jumped_since_ref)
            unlocked = low and stamp_s - self._locked_stamp_s > s.max_low_s
            if paper_rule or unlocked or self._jump_run >= s.k_jump or inconsistent:
                reason = _why_lost(paper_rule, unlocked, self._jump_run >= s.k_jump, inconsistent)
                self.pl = 1
                self.consistency.reset()
                self._lost_since_s = stamp_s if self._unseen_since_s is None else self._unseen_since_s
                self._high_run = 0
            elif not low and not suspicious and depth_m is not None and _valid(depth_m) and (warming or not suspect):
                self._set_reference(depth_m, stamp_s)
        else:
            may_recover = self.pl == 1 or s.recover_from_lost_on_psr
            self._high_run = self._high_run + 1 if high and agrees and may_recover else 0
            if self._high_run >= s.k_recover:
                reason = f"recovered: {self._high_run} high frames with the depth agreeing"
                self.pl = 0
                self._low_run = self._jump_run = 0
                self._locked_stamp_s = stamp_s
                if depth_m is not None and _valid(depth_m):
                    self._set_reference(depth_m, stamp_s)
            elif self.pl == 1 and stamp_s - self._lost_since_s > s.t_lost_s:
                reason = f"lost: not credible for {stamp_s - self._lost_since_s:.2f} s > t_lost_s {s.t_lost_s:g}"
                self.pl = 2
        return Assessment(
            psr=psr_value, psr_aver=self.psr_aver, pl=self.pl, low=low, high=high,
            depth_suspect=suspect, depth_jumped=jumped, previous_pl=previous,
            inconsistent=inconsistent, suspicious=suspicious,
            reason=self._values(reason, psr_value, depth_m) if reason else "",
        )

    def _values(self, reason: str, psr_value: float, depth_m: float | None) -> str:
        ref = "-" if self._ref_depth_m is None else f"{self._ref_depth_m:.2f}"
        depth = "none" if depth_m is None else f"{depth_m:.2f}"
        return (f"{reason} (psr {psr_value:.2f}, psr_aver {self.psr_aver:.2f}, depth {depth} m, "
                f"reference {ref} m, low run {self._low_run}, jump run {self._jump_run})")


def _why_lost(paper_rule: bool, unlocked: bool, jump_run: bool, inconsistent: bool) -> str:
    rules = [name for fired, name in ((paper_rule, "psr-low with the depth jumped or invalid (paper)"),
                                      (unlocked, "psr-low past max_low_s"), (jump_run, "depth jumped k_jump frames"),
                                      (inconsistent, "motion inconsistent")) if fired]
    return "not credible: " + " + ".join(rules)


def _valid(depth_m: float) -> bool:
    return math.isfinite(depth_m) and depth_m >= 0.0
