"""High-confidence update: learn() only while PL = 0, re-init resets PL, depth flows through."""

from __future__ import annotations

import numpy as np
import pytest

from services.tracker.credibility_motion import ConsistencySettings
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.following import Following, FollowingSettings, NotInitialised
from tests.services.tracker.fakes import TrackerFactory, exact_psr

CRED = CredibilitySettings(warmup_frames=3, w_min=0.5, w_max=0.8, k_low=2, k_recover=2, t_lost_s=0.5,
                           recover_from_lost_on_psr=True)  # the script visits PL 2 and comes back
IMAGE = np.zeros((120, 160, 3), np.uint8)
# warm-up at 10, occlusion at 3, back at 10
SCRIPT = [10.0] * 5 + [3.0] * 12 + [10.0] * 6


def run(following: Following, frames: int) -> list:
    return [following.step(IMAGE, stamp_s=0.1 * i) for i in range(frames)]


def test_fake_response_has_requested_psr() -> None:
    from services.tracker.psr import psr
    from tests.services.tracker.fakes import response_with_psr
    assert psr(response_with_psr(10.0)) == pytest.approx(exact_psr(10.0), rel=1e-6)
    assert exact_psr(10.0) == pytest.approx(10.0, rel=0.01)


def test_learn_only_while_pl0() -> None:
    factory = TrackerFactory(SCRIPT)
    following = Following(FollowingSettings(credibility=CRED), factory)
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    verdicts = run(following, len(SCRIPT))
    pls = [v.assessment.pl for v in verdicts]
    assert 1 in pls and 2 in pls and pls[-1] == 0  # the script visits every state
    for verdict in verdicts:
        assert verdict.learned == (verdict.assessment.pl == 0 and not verdict.assessment.low)
    assert any(v.assessment.low and v.assessment.pl == 0 for v in verdicts)  # held back too
    # the tracker's own call log: a learn() only ever follows a track() judged PL = 0
    calls = factory.made[0].calls
    learns_after = [pl for pl, v in zip(pls, verdicts) if v.learned]
    assert calls.count("learn") == len(learns_after) == following.learn_calls
    assert all(pl == 0 for pl in learns_after)


def test_scale_is_estimated_only_while_credible() -> None:
    factory = TrackerFactory(SCRIPT)
    following = Following(FollowingSettings(credibility=CRED), factory)
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    pls_before = [0]
    for i in range(len(SCRIPT)):
        pls_before.append(following.step(IMAGE, stamp_s=0.1 * i).assessment.pl)
    estimated = factory.made[0].scale_estimated
    assert estimated == [pl == 0 for pl in pls_before[:-1]]
    assert not all(estimated)  # the script does hide the target


def test_without_high_confidence_update_learns_every_frame() -> None:
    factory = TrackerFactory(SCRIPT)
    following = Following(FollowingSettings(credibility=CRED, high_confidence_update=False), factory)
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    verdicts = run(following, len(SCRIPT))
    assert all(v.learned for v in verdicts)
    assert any(v.assessment.pl >= 1 for v in verdicts)
    assert factory.made[0].calls.count("learn") == len(SCRIPT)


def test_reinit_resets_pl_new_tracker_new_track_id() -> None:
    factory = TrackerFactory([10.0] * 4 + [3.0] * 20)
    following = Following(FollowingSettings(credibility=CRED), factory)
    first = following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    assert first.track_id == 0 and first.learned and first.assessment.pl == 0
    run(following, 15)
    assert following.pl == 2
    again = following.start(IMAGE, (10.0, 10.0, 20.0, 40.0))
    assert again.track_id == 1
    assert again.assessment.previous_pl == 2 and again.assessment.changed
    assert following.pl == 0 and following.credibility.n_seen == 0
    assert len(factory.made) == 2
    assert following.step(IMAGE, 5.0).assessment.pl == 0


def test_failed_init_changes_nothing() -> None:
    following = Following(FollowingSettings(credibility=CRED), TrackerFactory([10.0]))
    with pytest.raises(ValueError):
        following.start(np.zeros((4, 4, 3), np.uint8), (0.0, 0.0, 2.0, 2.0))
    assert not following.active and following.track_id == -1


def test_step_before_start_raises() -> None:
    with pytest.raises(NotInitialised):
        Following(FollowingSettings(), TrackerFactory([10.0])).step(IMAGE, 0.0)


def test_depth_is_measured_in_the_tracked_box() -> None:
    depth = np.full((120, 160), 2500, np.uint16)
    following = Following(FollowingSettings(credibility=CRED), TrackerFactory([10.0]))
    assert following.start(IMAGE, (40.0, 30.0, 20.0, 40.0), depth, 0.001).depth_m == pytest.approx(2.5)
    assert following.step(IMAGE, 0.1, depth, 0.001).depth_m == pytest.approx(2.5)
    assert following.step(IMAGE, 0.2).depth_m == -1.0  # RGB-only frame


def test_rgbd_low_psr_with_steady_depth_stays_pl0() -> None:
    """Paper Fig. 7 T1: with depth, a PSR dip alone is deformation: PL stays 0. The dip frames are
    held back from learning unless ``learn_on_low_psr`` (the paper's literal rule) is set."""
    depth = np.full((120, 160), 2000, np.uint16)
    for literal in (False, True):
        following = Following(FollowingSettings(credibility=CRED, learn_on_low_psr=literal),
                              TrackerFactory([10.0] * 4 + [3.0] * 8))
        following.start(IMAGE, (40.0, 30.0, 20.0, 40.0), depth)
        verdicts = [following.step(IMAGE, 0.1 * i, depth) for i in range(12)]
        assert all(v.assessment.pl == 0 for v in verdicts)
        assert [v.learned for v in verdicts] == [True] * 4 + [literal] * 8


def test_literal_rule_learns_on_low_frames_before_pl1_but_never_at_pl1() -> None:
    following = Following(FollowingSettings(credibility=CRED, learn_on_low_psr=True), TrackerFactory(SCRIPT))
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    verdicts = run(following, len(SCRIPT))
    assert all(v.learned == (v.assessment.pl == 0) for v in verdicts)


def test_frames_whose_depth_jumped_are_not_learned_even_at_pl0() -> None:
    """Finding 7: the box on another surface at a high PSR (a look-alike behind the target) is
    still PL 0 for k_jump - 1 frames; the model must not learn those. (The motion-consistency test,
    off here, gives PL 1 at the first jump: test_credibility_motion.py.)"""
    near, far = np.full((120, 160), 2000, np.uint16), np.full((120, 160), 3500, np.uint16)
    no_motion_test = CRED.model_copy(update={"consistency": ConsistencySettings(enabled=False)})
    following = Following(FollowingSettings(credibility=no_motion_test), TrackerFactory([10.0] * 10))
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0), near)
    depths = [near] * 4 + [far] * 2 + [near] * 3
    verdicts = [following.step(IMAGE, 0.1 * i, d) for i, d in enumerate(depths)]
    assert [v.assessment.pl for v in verdicts] == [0] * 9
    assert [v.learned for v in verdicts] == [True] * 4 + [False] * 2 + [True] * 3
    assert [v.assessment.depth_jumped for v in verdicts] == [False] * 4 + [True] * 2 + [False] * 3


def test_frames_whose_box_has_no_valid_depth_are_not_learned() -> None:
    """Session 11, passer_between: the passer steps in front nearer than the sensor reads, the box's
    depth turns invalid while the PSR is still fine (PL 0): that frame is not high confidence. The image
    (so the PSR) stays the same; only the depth in the box turns invalid -- no reading, nearer than
    ``min_m``, beyond ``max_m`` -- and learning resumes once it is valid again."""
    valid = np.full((120, 160), 2000, np.uint16)
    no_reading, too_near, too_far = valid.copy(), valid.copy(), valid.copy()
    no_reading[30:70, 40:60] = 0  # the box (40, 30, 20, 40): its central region has no reading
    too_near[30:70, 40:60] = 300  # 0.3 m < min_m 0.5
    too_far[30:70, 40:60] = 6000  # 6 m > max_m 4.5
    depths = [valid] * 4 + [no_reading, too_near, too_far] + [valid] * 3
    for allowed in (False, True):
        factory = TrackerFactory([10.0] * len(depths))
        following = Following(FollowingSettings(credibility=CRED, learn_on_invalid_depth=allowed), factory)
        following.start(IMAGE, (40.0, 30.0, 20.0, 40.0), valid)
        verdicts = [following.step(IMAGE, 0.1 * (i + 1), d) for i, d in enumerate(depths)]
        assert [v.depth_m for v in verdicts[4:7]] == [-1.0] * 3
        assert [v.assessment.pl for v in verdicts] == [0] * len(depths)  # PL is left as it is
        assert not any(v.assessment.low for v in verdicts)
        assert [v.learned for v in verdicts] == [True] * 4 + [allowed] * 3 + [True] * 3
        assert factory.made[0].calls.count("learn") == following.learn_calls == sum(v.learned for v in verdicts)


def test_rgb_only_frames_are_learned_without_depth() -> None:
    """No depth at all (OTB, a webcam) is not an invalid depth: the high-confidence update is the PSR's."""
    following = Following(FollowingSettings(credibility=CRED), TrackerFactory([10.0] * 8))
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    verdicts = [following.step(IMAGE, 0.1 * (i + 1)) for i in range(8)]
    assert all(v.learned and v.depth_m == -1.0 for v in verdicts)
