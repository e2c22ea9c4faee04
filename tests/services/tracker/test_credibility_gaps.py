"""A gap in the frames (a router restart, a frozen camera) counts as time she was not seen (issue 14)."""

from __future__ import annotations

from services.tracker.credibility import Credibility
from tests.services.tracker.test_credibility import SCRIPT, run, warmed

LOW, HIGH = (4.0, 2.0), (10.0, 2.0)   # PSR against a PSR_Aver of 10, depth steady at 2 m


def test_a_loss_right_after_a_long_gap_is_pl2_on_the_next_frame() -> None:
    cred = warmed(depth=2.0)                               # frames at 0.0-0.2 s
    # the stream stops for 4.8 s; the box is on the background when it comes back (invalid depth):
    # PL 1 at once (a low PSR 1.5 s after the last high frame), PL 2 on the next frame
    assert run(cred, [(4.0, -1.0)] * 3, t0=5.0) == [1, 2, 2]


def test_without_the_rule_the_same_loss_waits_t_lost_s() -> None:
    cred = Credibility(SCRIPT.model_copy(update={"frame_gap_is_lost": False}))
    run(cred, [(10.0, 2.0)] * 3)
    pls = run(cred, [(4.0, -1.0)] * 14, t0=5.0)
    assert pls[:3] == [1, 1, 1] and pls[-1] == 2 and pls.index(2) in (10, 11)   # 1.0 s after PL 1


def test_a_credible_frame_after_the_gap_means_she_was_found() -> None:
    cred = warmed(depth=2.0)
    assert run(cred, [HIGH] * 3, t0=5.0) == [0] * 3
    pls = run(cred, [(4.0, -1.0)] * 14, t0=5.3)            # a loss later on: the usual t_lost_s
    assert pls[:3] == [0, 1, 1] and pls.index(2) in (11, 12)   # 1.0 s after PL 1


def test_short_gaps_change_nothing() -> None:
    cred = warmed(depth=2.0)
    pls = run(cred, [LOW] * 2 + [(4.0, -1.0)] * 14, t0=0.3, dt=0.4)   # 0.4 s between frames < t_lost_s
    assert pls[:3] == [0, 0, 1] and pls[3:5] == [1, 1] and pls[5] == 2
