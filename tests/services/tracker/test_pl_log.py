"""Which rule changed PL, as the tracker logs it (issue 14: a loss after a fault must be traceable)."""

from __future__ import annotations

import logging

import pytest

from services.tracker.credibility import Assessment, Credibility
from services.tracker.pl_log import PLChangeLog
from tests.services.tracker.test_credibility import SCRIPT, warmed


def _changes(cred: Credibility, script: list[tuple[float, float | None]], t0: float = 0.0,
             dt: float = 0.1) -> list[Assessment]:
    out = [cred.update(p, d, t0 + i * dt) for i, (p, d) in enumerate(script)]
    assert all(bool(a.reason) == a.changed for a in out), [(a.pl, a.reason) for a in out]
    return [a for a in out if a.changed]


def test_each_rule_names_itself_with_its_values() -> None:
    paper = _changes(warmed(depth=2.0), [(4.0, 2.0), (4.0, -1.0)])
    assert len(paper) == 1 and "psr-low with the depth jumped or invalid" in paper[0].reason
    assert "psr 4.00" in paper[0].reason and "depth -1.00 m" in paper[0].reason
    assert "reference 2.00 m" in paper[0].reason
    jump = _changes(warmed(depth=2.0), [(10.0, 3.5)] * 3)
    assert len(jump) == 1 and "depth jumped k_jump frames" in jump[0].reason
    assert "psr-low" not in jump[0].reason and "depth 3.50 m" in jump[0].reason
    unlocked = _changes(warmed(depth=2.0), [(4.0, 2.0)] * 20, t0=0.3)
    assert len(unlocked) == 1 and "psr-low past max_low_s" in unlocked[0].reason


def test_loss_and_recovery_are_named() -> None:
    changes = _changes(warmed(), [(4.0, None)] * 14, t0=1.0)
    assert [(a.previous_pl, a.pl) for a in changes] == [(0, 1), (1, 2)]
    assert changes[1].reason.startswith("lost: not credible for 1.1")
    cred = Credibility(SCRIPT.model_copy(update={"recover_from_lost_on_psr": False}))
    _changes(cred, [(10.0, None)] * 3 + [(4.0, None)] * 2)
    back = _changes(cred, [(10.0, None)] * 2)
    assert len(back) == 1 and back[0].pl == 0 and back[0].reason.startswith("recovered: 2 high frames")


def _assessment(pl: int, previous: int) -> Assessment:
    return Assessment(psr=1.0, psr_aver=2.0, pl=pl, low=True, high=False, depth_suspect=True,
                      depth_jumped=False, previous_pl=previous, reason=f"rule {previous}->{pl}")


def test_the_log_is_rate_limited_and_says_what_it_left_out(caplog: pytest.LogCaptureFixture) -> None:
    logger = logging.getLogger("tests.pl_log")
    pl_log = PLChangeLog(logger, burst=2, period_s=1.0)
    with caplog.at_level(logging.INFO, logger="tests.pl_log"):
        logged = [pl_log.changed(i, _assessment(i % 2, 1 - i % 2), now_s=0.1 * i) for i in range(5)]
        assert logged == [True, True, False, False, False]
        assert pl_log.changed(9, _assessment(2, 1), now_s=1.05)
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == "frame 0: PL 1 -> 0: rule 1->0"
    assert lines[-1] == "frame 9: PL 1 -> 2: rule 1->2 [3 earlier changes not logged]"
    assert len(lines) == 3
