"""The tracker's pending init, the recent frames it may start on, and what it says while it has
no target (pure: no bus).

An init names the frame its box belongs to (``frame_seq``). The last ``frame_history`` processed
frames are kept: the tracker starts on that exact frame if it is still there, waits (up to
``init_wait_s``) if it has not arrived yet, and otherwise starts on the newest frame. A newer init
replaces a pending one. Inits arrive on the bus's threads, frames on the service loop: a lock
guards both.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict

from shared.schemas import RGBDFrame, TargetInit

__all__ = ["HOW_TO_GIVE_A_TARGET", "NO_TARGET_WARN_S", "InitSlot", "NoTargetWatch"]

NO_TARGET_WARN_S = 1.0
"""Frames arrive but no target is known this long: say so, and how to give one (once per stretch)."""
HOW_TO_GIVE_A_TARGET = (
    "give one: a TargetInit on reid/init (re-id enrols the person's face, or a replayed recording "
    "holds one), the tracker/init queryable, --init-box X,Y,W,H, or --init-from-groundtruth "
    "(a dataset or the simulator publishing camera/groundtruth)")


class _PendingInit(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    init: TargetInit
    queued_s: float


class InitSlot:
    """One pending init and the last ``frame_history`` frames' images, by ``seq``."""

    def __init__(self, frame_history: int, init_wait_s: float, clock: Callable[[], float]) -> None:
        self._frame_history = frame_history
        self._init_wait_s = init_wait_s
        self._clock = clock
        self._lock = threading.Lock()
        self._pending: _PendingInit | None = None
        self._history: collections.OrderedDict[int, np.ndarray] = collections.OrderedDict()

    def queue(self, init: TargetInit) -> None:
        """Make ``init`` the pending one (it replaces any other)."""
        with self._lock:
            self._pending = _PendingInit(init=init, queued_s=self._clock())

    def remember(self, frame: RGBDFrame) -> None:
        """Keep ``frame``'s image; a ``seq`` that goes back (the source restarted) forgets the others."""
        with self._lock:
            if self._history and frame.seq <= next(reversed(self._history)):
                self._history.clear()  # the source restarted its numbering: old frames are another run
            self._history[frame.seq] = frame.rgb
            while len(self._history) > self._frame_history:
                self._history.popitem(last=False)

    def take(self, frame: RGBDFrame) -> tuple[TargetInit, np.ndarray] | None:
        """The pending init and the image to start on, if it is due on ``frame`` (the newest)."""
        with self._lock:
            pending = self._pending
            if pending is None:
                return None
            wanted = pending.init.frame_seq
            if wanted in self._history:
                image = self._history[wanted]
            elif frame.seq >= wanted or self._clock() - pending.queued_s > self._init_wait_s:
                image = frame.rgb
            else:
                return None
            self._pending = None
        return pending.init, image


class NoTargetWatch:
    """Counts the frames that came with no target to track, and warns once per such stretch when it
    has lasted ``NO_TARGET_WARN_S``, naming the ways to give one."""

    def __init__(self, clock: Callable[[], float], logger: logging.Logger) -> None:
        self._clock = clock
        self._log = logger
        self.frames = 0  # frames dropped for want of a target, in all stretches
        self._since: float | None = None  # first frame of the current stretch without a target
        self._said = False

    def frame(self) -> None:
        """A frame arrived and there is no target."""
        self.frames += 1
        now = self._clock()
        self._since = now if self._since is None else self._since
        if not self._said and now - self._since >= NO_TARGET_WARN_S:
            self._said = True
            self._log.warning("frames arrive but there is no target (%d dropped in %.1f s); %s",
                              self.frames, now - self._since, HOW_TO_GIVE_A_TARGET)

    def found(self) -> None:
        """There is a target: the stretch without one is over."""
        self._since, self._said = None, False
