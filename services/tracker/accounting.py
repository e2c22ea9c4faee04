"""Where every numbered frame went: the tracker's ``dropped`` count (pure: no bus).

Every frame a source numbered ends as a ``TargetTrack``, dropped, or rejected. Dropped frames are
counted from the gaps in the ``seq`` of the frames the tracker *took* (passed the frame gate and
the freshness check, and were processed without an error): that covers the frames overwritten in
the latest-only slot and those lost on the way, which the service never sees. A ``seq`` that goes
back means the source restarted: no gap is counted then.

A refused frame (rejected at the door, or by an error while processing it) never moves this
bookkeeping: its ``seq`` is whatever its sender wrote. A forged or corrupt frame numbered 2 after
frame 999 used to make frame 1000 look like a restart's 998th frame, and one numbered 10**9 added
the billion frames "before" it, so ``dropped`` grew by frames nobody lost. A refused frame whose
``seq`` falls in the next gap is taken out of that gap instead, since it is counted as rejected
already (a camera frame refused as stale, then the next one: no frame dropped). So a refused
frame can only move a frame from dropped to rejected, each ``seq`` once, never add one.

A frame taken whose track is not sent because an initialisation made it stale is dropped too
(``services.tracker.service``), as are the frames taken while no target was known
(``services.tracker.inits.NoTargetWatch`` counts those).
"""

from __future__ import annotations

import logging

__all__ = ["FrameAccount"]

REFUSED_MEMORY = 4096
"""Refused ``seq`` values kept per gap; beyond it a flood's further ones are not kept (a real frame
refused then may be counted both dropped and rejected, never lost from the count)."""


class FrameAccount:
    """The ``seq`` bookkeeping of one frame stream, and the frames dropped for each reason."""

    def __init__(self, logger: logging.Logger) -> None:
        self._log = logger
        self._last: int | None = None     # the newest frame taken
        self._refused: set[int] = set()   # refused frames numbered after it
        self.missed = 0                   # in the gaps between frames taken
        self.not_sent = 0                 # taken, but their track was stale before it could be sent

    @property
    def dropped(self) -> int:
        """The frames dropped for want of a target are not in it (NoTargetWatch counts them)."""
        return self.missed + self.not_sent

    def refused(self, seq: int) -> None:
        """A frame was refused (counted as rejected): it may fill the next gap, nothing else."""
        if (self._last is None or seq > self._last) and len(self._refused) < REFUSED_MEMORY:
            self._refused.add(seq)

    def taken(self, seq: int) -> None:
        """A frame was taken: count the frames numbered since the last one and neither seen nor refused."""
        last, self._last = self._last, seq
        refused, self._refused = self._refused, set()
        if last is None:
            return
        if seq <= last:
            self._log.info("frame seq went back from %d to %d: the source restarted", last, seq)
            return
        self.missed += seq - last - 1 - sum(1 for r in refused if r < seq)
