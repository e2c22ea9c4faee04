"""Bad ROS input: one exception with a kind, and a tally that logs each kind once."""

from __future__ import annotations

import collections
import logging
import threading
from typing import Literal

from shared.runtime import Counters

log = logging.getLogger("humanfollow.ros2")

RejectKind = Literal[
    "garbage-cdr", "bad-attachment", "wrong-encoding", "size-mismatch", "nan-pose",
    "stale-stamp", "non-monotonic-stamp", "bad-camera-info",
]


class RosInputError(ValueError):
    """A ROS message the bridge drops: ``kind`` says why (counted per kind)."""

    def __init__(self, kind: RejectKind, message: str) -> None:
        super().__init__(message)
        self.kind = kind


class RejectTally:
    """Counts rejected messages per kind (and in ``counters.rejected``); logs the first of each kind
    per topic only."""

    def __init__(self, counters: Counters | None = None) -> None:
        self.counters = counters
        self.by_kind: collections.Counter[str] = collections.Counter()
        self._logged: set[tuple[str, str]] = set()
        self._lock = threading.Lock()

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.by_kind.values())

    def reject(self, topic: str, error: RosInputError) -> None:
        with self._lock:
            self.by_kind[error.kind] += 1
            if self.counters is not None:  # Health.rejected
                self.counters.rejected += 1
            first = (topic, error.kind) not in self._logged
            self._logged.add((topic, error.kind))
        if first:
            log.warning("ros2: dropped %s on %s: %s (further ones are counted, not logged)",
                        error.kind, topic, error)

    def summary(self) -> str:
        """The kinds seen so far (changes only when a new kind appears, so Health logs it once)."""
        with self._lock:
            kinds = sorted(self.by_kind)
        return f"rejected ROS input: {', '.join(kinds)}" if kinds else ""
