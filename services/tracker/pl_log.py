"""One INFO line per change of the Person-Lost state, saying which rule changed it, rate-limited.

A loss after a fault (a router restart, a burst of bad frames) is traced from these lines: the
rule (PSR low with the depth jumped, PSR low too long, depth jumped, motion inconsistent, lost
for t_lost_s, recovered) and its values come from the credibility core (``Assessment.reason``).
PL can flicker frame by frame; past ``burst`` lines in ``period_s`` the changes are counted, and
the next line logged says how many were left out.
"""

from __future__ import annotations

import logging

from services.tracker.credibility import Assessment


class PLChangeLog:
    """Logs PL changes on ``logger``, at most ``burst`` lines per ``period_s`` seconds."""

    def __init__(self, logger: logging.Logger, burst: int = 5, period_s: float = 1.0) -> None:
        self.logger = logger
        self.burst, self.period_s = burst, period_s
        self._window_s = -float("inf")
        self._in_window = 0
        self.suppressed = 0

    def changed(self, frame_seq: int, assessment: Assessment, now_s: float) -> bool:
        """Log this change unless the rate limit holds it back; True if it was logged."""
        if now_s - self._window_s >= self.period_s:
            self._window_s, self._in_window = now_s, 0
        if self._in_window >= self.burst:
            self.suppressed += 1
            return False
        self._in_window += 1
        left_out, self.suppressed = self.suppressed, 0
        more = f" [{left_out} earlier changes not logged]" if left_out else ""
        self.logger.info("frame %d: PL %d -> %d: %s%s", frame_seq, assessment.previous_pl, assessment.pl,
                         assessment.reason or "no rule given", more)
        return True
