"""Every arrow of the PL state machine (Fig. 4); eqs. (1)-(3) are in test_psr_equations.py."""

from __future__ import annotations

import pytest

from services.tracker.credibility import Credibility
from services.tracker.credibility_settings import CredibilitySettings

# Small numbers so the scripted sequences stay readable.
# The paper's arrows, PL 2 -> 0 on PSR included (the default leaves PL 2 to re-identification:
# see test_by_default_only_a_reinit_ends_pl2).
SCRIPT = CredibilitySettings(
    warmup_frames=3, w_min=0.5, w_max=0.8, k_low=2, k_recover=2, t_lost_s=1.0,
    depth_jump_m=0.5, target_speed_mps=0.0, recover_from_lost_on_psr=True,
)


# --- Fig. 4 state machine -----------------------------------------------------------------------
def run(cred: Credibility, script: list[tuple[float, float | None]], t0: float = 0.0,
        dt: float = 0.1) -> list[int]:
    return [cred.update(p, d, t0 + i * dt).pl for i, (p, d) in enumerate(script)]


def warmed(depth: float | None = None) -> Credibility:
    cred = Credibility(SCRIPT)
    run(cred, [(10.0, depth)] * 3)
    assert cred.psr_aver == pytest.approx(10.0)
    return cred


def test_warmup_frames_never_leave_pl0() -> None:
    cred = Credibility(SCRIPT)
    assert run(cred, [(10.0, None), (0.1, None), (0.1, None)]) == [0, 0, 0]


def test_rgb_only_low_psr_for_k_low_frames_gives_pl1() -> None:
    cred = warmed()
    assert run(cred, [(4.0, None), (4.0, None)]) == [0, 1]
    assert cred.psr_aver == pytest.approx(10.0)  # low frames stay out of the average


def test_low_run_interrupted_restarts_count() -> None:
    cred = warmed()
    assert run(cred, [(4.0, None), (9.0, None), (4.0, None), (4.0, None)]) == [0, 0, 0, 1]


def test_low_psr_with_stable_depth_stays_credible() -> None:
    """Paper Fig. 7 T1: deformation lowers PSR, but the depth is steady -> not lost."""
    cred = warmed(depth=2.0)
    assert run(cred, [(4.0, 2.1)] * 5) == [0] * 5


def test_a_long_low_spell_at_a_steady_depth_gives_pl1() -> None:
    """Deformation does not last: ``max_low_s`` (1.5 s) after the last high frame a low frame is
    PL 1 even at a steady depth (open-loop indoor_route: the box on the floor where she turned
    the corner, PSR 0.3-0.5 of PSR_Aver for 8 s, PL 0 throughout)."""
    cred = warmed(depth=2.0)                             # last high frame: t = 0.2
    pls = run(cred, [(4.0, 2.0)] * 20, t0=0.3)           # t = 0.3 ... 2.2
    assert pls[:12] == [0] * 12                          # up to t = 1.4
    assert pls[-3:] == [1] * 3 and pls.count(1) == len(pls) - pls.index(1)


def test_a_middling_frame_does_not_renew_the_lock_but_a_high_one_does() -> None:
    cred = warmed(depth=2.0)
    middling = [(4.0, 2.0)] * 4 + [(7.0, 2.0)]          # 7 lies between w_min and w_max of 10
    assert run(cred, middling * 4, t0=0.3)[-1] == 1
    cred = warmed(depth=2.0)
    renewed = [(4.0, 2.0)] * 9 + [(10.0, 2.0)]
    assert run(cred, renewed * 3, t0=0.3) == [0] * 30


def test_low_psr_then_depth_jump_gives_pl1() -> None:
    cred = warmed(depth=2.0)
    assert run(cred, [(4.0, 2.1), (4.0, 2.1), (4.0, 1.0)]) == [0, 0, 1]


def test_low_psr_with_invalid_depth_gives_pl1() -> None:
    cred = warmed(depth=2.0)
    assert run(cred, [(4.0, 2.0), (4.0, -1.0)]) == [0, 1]


def test_a_one_frame_depth_glitch_stays_credible() -> None:
    cred = warmed(depth=2.0)
    assert run(cred, [(10.0, 3.5), (10.0, 2.0)] * 3) == [0] * 6


def test_a_sustained_depth_jump_gives_pl1_whatever_the_psr() -> None:
    """Finding 7: a look-alike or a textured background keeps the PSR high, but the person cannot
    be 1.5 m away from where they were a frame ago."""
    cred = warmed(depth=2.0)
    assert run(cred, [(10.0, 3.5)] * 4) == [0, 0, 1, 1]
    assert cred.reference_depth_m == pytest.approx(2.0)


def test_pl1_to_pl2_after_t_lost_seconds() -> None:
    cred = warmed()
    pls = run(cred, [(4.0, None)] * 14, t0=1.0, dt=0.1)
    # PL = 1 at t = 1.1; PL = 2 once t - 1.1 > 1.0, i.e. at t = 2.2 (index 12)
    assert pls[:2] == [0, 1]
    assert pls[2:12] == [1] * 10
    assert pls[12:] == [2, 2]


def test_t_lost_uses_stamps_not_frame_counts() -> None:
    cred = warmed()
    assert run(cred, [(4.0, None)] * 3, t0=0.0, dt=0.9) == [0, 1, 1]
    assert cred.update(4.0, None, 1.8 + 1.01).pl == 2


def test_pl1_to_pl0_after_k_recover_high_frames() -> None:
    cred = warmed()
    run(cred, [(4.0, None)] * 2)
    assert cred.pl == 1
    assert run(cred, [(9.0, None), (7.0, None), (9.0, None), (9.0, None)]) == [1, 1, 1, 0]


def test_recovery_needs_depth_agreeing_with_last_credible() -> None:
    cred = warmed(depth=2.0)
    run(cred, [(4.0, 2.0), (4.0, -1.0)])
    assert cred.pl == 1
    # high PSR on a different object (1 m nearer) does not recover ...
    assert run(cred, [(9.0, 1.0)] * 3) == [1, 1, 1]
    # ... nor on invalid depth; the person back at ~2 m does
    assert run(cred, [(9.0, -1.0), (9.0, 2.2), (9.0, 2.1)]) == [1, 1, 0]


def test_recovery_tolerance_grows_with_time_since_credible() -> None:
    settings = SCRIPT.model_copy(update={"target_speed_mps": 1.0, "t_lost_s": 3.0})
    cred = Credibility(settings)
    run(cred, [(10.0, 2.0)] * 3)  # last credible depth 2.0 at t = 0.2
    run(cred, [(4.0, 2.0), (4.0, -1.0)], t0=0.3)
    # at t = 2.2 the tolerance is 0.5 + 1.0 * 2.0 = 2.5 m: 4.0 m agrees
    assert run(cred, [(9.0, 4.0), (9.0, 4.0)], t0=2.2) == [1, 0]


def test_pl2_to_pl0_by_psr() -> None:
    cred = warmed()
    run(cred, [(4.0, None)] * 14, t0=1.0)
    assert cred.pl == 2
    assert run(cred, [(9.0, None), (9.0, None)], t0=3.0) == [2, 0]


def test_by_default_only_a_reinit_ends_pl2() -> None:
    """A look-alike can score as high as the target after a long absence: PL 2 waits for re-id."""
    cred = Credibility(SCRIPT.model_copy(update={"recover_from_lost_on_psr": False}))
    run(cred, [(10.0, None)] * 3)
    run(cred, [(4.0, None)] * 2)
    assert cred.pl == 1
    assert run(cred, [(9.0, None)] * 2, t0=0.6) == [1, 0]  # short loss: PSR alone recovers
    run(cred, [(4.0, None)] * 14, t0=1.0)
    assert cred.pl == 2
    assert run(cred, [(9.0, None)] * 10, t0=3.0) == [2] * 10
    cred.reset()  # re-identification re-initialised the tracker
    assert cred.update(9.0, None, 5.0).pl == 0


def test_reinit_from_pl2_resets_to_pl0_and_rewarms() -> None:
    cred = warmed(depth=2.0)
    run(cred, [(4.0, -1.0)] * 20, t0=1.0)
    assert cred.pl == 2
    cred.reset()
    assert cred.pl == 0 and cred.n_seen == 0 and cred.reference_depth_m is None
    a = cred.update(30.0, 3.0, 10.0)
    assert a.pl == 0 and a.psr_aver == pytest.approx(30.0) and not a.changed
    # the new warm-up takes every frame as credible
    assert run(cred, [(1.0, -1.0)] * 2, t0=10.1) == [0, 0]


def test_assessment_reports_transition() -> None:
    cred = warmed()
    first = cred.update(4.0, None, 1.0)
    second = cred.update(4.0, None, 1.1)
    assert first.low and not first.changed
    assert second.changed and second.previous_pl == 0 and second.pl == 1
    assert second.depth_suspect  # RGB-only: the depth condition is dropped (always satisfied)


def test_occluder_arriving_before_psr_drops_is_still_a_jump() -> None:
    """Depth jumps to the occluder while PSR is only middling: not the new reference."""
    cred = warmed(depth=2.0)
    assert run(cred, [(7.0, 1.2), (7.0, 1.2), (4.0, 1.2), (4.0, 1.2)], t0=0.3) == [0, 0, 1, 1]
    assert cred.reference_depth_m == pytest.approx(2.0)


def test_high_psr_at_a_jumped_depth_never_becomes_the_reference() -> None:
    """The distractor scenario: the box left the target for a look-alike a metre behind, whose
    PSR stays above PSR_Aver*w_max. Its depth is no new reference, however high the PSR, and
    recovery from PL 1 needs the old one."""
    cred = warmed(depth=2.0)
    verdicts = [cred.update(10.0, 3.2, 0.3 + 0.1 * i) for i in range(8)]
    assert [v.pl for v in verdicts] == [0, 0, 1, 1, 1, 1, 1, 1]
    assert all(v.depth_jumped and v.high for v in verdicts)
    assert cred.reference_depth_m == pytest.approx(2.0)
    assert run(cred, [(10.0, 2.1)] * 2, t0=1.1) == [1, 0]   # back at the person's depth


def test_psr_collapse_after_the_box_slid_onto_a_pillar_gives_pl1() -> None:
    """The box slid onto the pillar and the PSR stayed high there for a few frames, then
    collapsed while the depth drifted smoothly: PL 1 on the third jumped frame, not later."""
    cred = warmed(depth=2.7)
    assert run(cred, [(10.0, 1.9), (9.0, 1.8), (4.0, 1.75), (4.0, 1.7)], t0=0.3) == [0, 0, 1, 1]
    assert cred.reference_depth_m == pytest.approx(2.7)


def test_jump_on_one_high_frame_then_low_psr_gives_pl1() -> None:
    """CI run of short_disappearance: the box slid onto the pillar (2.71 -> 1.74 m) on a frame
    whose PSR was still above PSR_Aver*w_max, then the PSR collapsed while the depth drifted
    smoothly (the robot approaching the pillar). That one frame must not become the reference."""
    cred = Credibility(SCRIPT.model_copy(update={"target_speed_mps": 1.5}))
    run(cred, [(10.0, 2.7)] * 3)
    script = [(9.0, 1.74), (7.5, 1.65), (4.0, 1.57), (2.0, 1.38), (2.0, 1.35), (2.0, 1.31)]
    assert run(cred, script, t0=0.3) == [0, 0, 1, 1, 1, 1]
    assert cred.reference_depth_m == pytest.approx(2.7)


def test_a_jump_run_counts_jumped_frames_at_any_wrong_depth() -> None:
    """The box wandering over surfaces at different wrong depths is still off the person."""
    cred = warmed(depth=2.0)
    assert run(cred, [(10.0, 2.8), (10.0, 3.5), (10.0, 1.2)], t0=0.3) == [0, 0, 1]


def test_depth_tolerance_grows_while_depth_is_invalid() -> None:
    settings = SCRIPT.model_copy(update={"target_speed_mps": 1.5})
    cred = Credibility(settings)
    run(cred, [(10.0, 2.0)] * 3)                      # reference 2.0 m at t = 0.2
    run(cred, [(7.0, -1.0)] * 5, t0=0.3)              # 0.5 s without a valid reading
    # at t = 1.0 the tolerance is 0.5 + 1.5 * 0.8 = 1.7 m: 3.0 m is no jump, so PSR dips stay PL 0
    assert run(cred, [(4.0, 3.0)] * 3, t0=1.0) == [0, 0, 0]


def test_aver_frozen_while_lost() -> None:
    """A PSR in the update band (>= w_min * aver) would pull eq. (2) down; not while PL >= 1."""
    cred = warmed()
    run(cred, [(4.0, None)] * 2)
    assert cred.pl == 1
    run(cred, [(6.0, None)] * 30, t0=0.5)
    assert cred.psr_aver == pytest.approx(10.0)
    literal = Credibility(SCRIPT.model_copy(update={"freeze_aver_when_lost": False}))
    run(literal, [(10.0, None)] * 3 + [(4.0, None)] * 2)
    run(literal, [(6.0, None)] * 30, t0=0.5)
    assert literal.psr_aver < 7.0  # decayed towards the lost state ...
    assert literal.pl == 0         # ... until 6 > 0.8 * aver: a false recovery


def test_depth_tolerance_stops_growing_after_t_lost() -> None:
    settings = SCRIPT.model_copy(update={"target_speed_mps": 1.5, "t_lost_s": 1.0})
    cred = Credibility(settings)
    run(cred, [(10.0, 2.0)] * 3)                     # reference 2.0 m at t = 0.2
    run(cred, [(4.0, -1.0)] * 2, t0=0.3)             # PL 1
    # 10 s later the tolerance is 0.5 + 1.5 * 1.0 = 2.0 m, not 15.5 m: 4.5 m does not agree
    assert run(cred, [(9.0, 4.5)] * 3, t0=10.0) == [2, 2, 2]
    assert run(cred, [(9.0, 3.9)] * 2, t0=11.0) == [2, 0]


# --- the depth jump is an event since the last credible depth (docs/closed_loop.md, finding 5) ---
def test_jump_then_smooth_drift_on_occluder_gives_pl1() -> None:
    """The box slides off the target: one frame jumps to the occluder, then the occluder's depth
    drifts smoothly back into the walking allowance. The jump still counts for the low run."""
    cred = Credibility(SCRIPT.model_copy(update={"target_speed_mps": 1.5}))
    # t = 0.3: PSR middling, depth jumps to 1.4 (occluder edge); t = 0.4: PSR low, depth back
    # near the reference (2.8 m, within 0.5 + 1.5 * 0.2); t = 0.5: low again, smooth depth
    run(cred, [(10.0, 2.45)] * 3)
    assert run(cred, [(7.0, 1.4), (4.0, 2.8), (4.0, 2.76), (4.0, 2.72)], t0=0.3) == [0, 0, 1, 1]
    assert cred.reference_depth_m == pytest.approx(2.45)


def test_without_the_jump_the_same_smooth_dip_stays_credible() -> None:
    """Control for the test above: no jump since the reference -> deformation, PL stays 0."""
    cred = Credibility(SCRIPT.model_copy(update={"target_speed_mps": 1.5}))
    run(cred, [(10.0, 2.45)] * 3)
    assert run(cred, [(7.0, 2.5), (4.0, 2.8), (4.0, 2.76), (4.0, 2.72)], t0=0.3) == [0, 0, 0, 0]


def test_credible_frame_clears_the_jump() -> None:
    """A jump that a later credible frame (depth agreeing) answers is forgotten."""
    cred = Credibility(SCRIPT.model_copy(update={"target_speed_mps": 1.5}))
    run(cred, [(10.0, 2.45)] * 3)
    run(cred, [(7.0, 1.4), (10.0, 2.5)], t0=0.3)
    assert run(cred, [(4.0, 2.55), (4.0, 2.6), (4.0, 2.6)], t0=0.5) == [0, 0, 0]


def test_low_psr_smooth_drift_with_stale_reference_gives_pl1() -> None:
    """Finding 5: the target was out of depth range for > t_lost_s (reference stale, allowance
    2 m), then the box slides onto an occluder whose depth is in reach and drifts smoothly
    (2.6 -> 1.9 m): the stale reference cannot vouch for it, so the low run gives PL 1."""
    settings = SCRIPT.model_copy(update={"target_speed_mps": 1.5, "t_lost_s": 1.0})
    cred = Credibility(settings)
    run(cred, [(10.0, 2.8)] * 3)                          # reference 2.8 m at t = 0.2
    run(cred, [(10.0, -1.0)] * 12, t0=0.3)                # beyond range, PSR fine: PL 0
    assert cred.pl == 0
    drift = [2.6 - 0.1 * i for i in range(8)]            # 2.6 -> 1.9 m, 0.1 m per frame
    pls = run(cred, [(4.0, d) for d in drift], t0=1.5)
    assert pls[:2] == [0, 1]
    literal = Credibility(settings)                       # a fresh reference does vouch
    run(literal, [(10.0, 2.8)] * 3)
    assert run(literal, [(4.0, d) for d in drift[:4]], t0=0.3) == [0] * 4


def test_stale_reference_still_allows_recovery() -> None:
    """The stale rule is for leaving PL 0 only: the person back near the old depth recovers."""
    settings = SCRIPT.model_copy(update={"target_speed_mps": 1.5, "t_lost_s": 1.0})
    cred = Credibility(settings)
    run(cred, [(10.0, 2.0)] * 3)
    run(cred, [(4.0, -1.0)] * 2, t0=0.3)
    assert cred.pl == 1
    assert run(cred, [(9.0, 2.3)] * 2, t0=5.0) == [2, 0]


# --- re-id's identity check at PL 0 (issue 19) ----------------------------------------------------
def test_a_failed_identity_check_gives_pl1_at_once_then_pl2_after_t_lost() -> None:
    cred = warmed(2.0)
    assert cred.identity_failed(confirmed=False, stamp_s=0.35) == 1
    # a high PSR at her depth the next frame does not undo it: PL 1 needs k_recover high frames
    assert run(cred, [(10.0, 2.0)], t0=0.4) == [1]
    cred = warmed(2.0)
    cred.identity_failed(confirmed=False, stamp_s=0.35)
    assert run(cred, [(4.0, 2.0)] * 12, t0=0.4) == [1] * 10 + [2, 2]   # 1.0 s after the failure


def test_a_confirmed_mismatch_gives_pl2_which_psr_alone_never_ends() -> None:
    cred = Credibility(SCRIPT.model_copy(update={"recover_from_lost_on_psr": False}))
    run(cred, [(10.0, 2.0)] * 3)
    assert cred.identity_failed(confirmed=True, stamp_s=0.35) == 2
    assert run(cred, [(10.0, 2.0)] * 10, t0=0.4) == [2] * 10
    assert cred.identity_failed(confirmed=False, stamp_s=1.5) == 2   # a later failed check cannot lower it
