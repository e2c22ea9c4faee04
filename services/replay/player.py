"""Replay timing, independent of the bus: when each recorded message is released.

``OriginalTiming`` reproduces the receive-time gaps of the recording (divided by ``rate``;
rate 0 = no waiting). ``Lockstep`` releases a frame only once the consumer acknowledged the
previous frame (a ``TargetTrack`` whose ``frame_seq`` is that frame's ``seq``, or any later
one) or ``timeout_s`` passed; non-frame messages go out immediately, in recorded order.
A tracker without a target answers nothing: see ``Lockstep`` for how frames go on then.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class OriginalTiming:
    """Due times on the monotonic clock from recorded log times."""

    def __init__(self, rate: float) -> None:
        if rate < 0:
            raise ValueError(f"rate must be >= 0, got {rate}")
        self.rate = rate
        self._start: float | None = None
        self._first_ns = 0

    def due(self, log_time_ns: int) -> float:
        now = time.monotonic()
        if self._start is None:
            self._start, self._first_ns = now, log_time_ns
        if self.rate == 0:
            return now
        return self._start + max(0, log_time_ns - self._first_ns) / 1e9 / self.rate


class Acks:
    """Frame sequence numbers acknowledged by the consumer (fed from a bus callback)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._highest = -1
        self._seen: set[int] = set()

    @property
    def any(self) -> bool:
        """The consumer has answered at least one frame."""
        with self._cond:
            return self._highest >= 0

    def ack(self, frame_seq: int) -> None:
        with self._cond:
            self._seen.add(frame_seq)
            self._highest = max(self._highest, frame_seq)
            self._cond.notify_all()

    def wait(self, frame_seq: int, timeout: float, stopping: threading.Event) -> bool:
        """True once ``frame_seq`` (or a later frame) is acknowledged; False on timeout or stop."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while frame_seq not in self._seen and self._highest <= frame_seq:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or stopping.is_set():
                    return False
                self._cond.wait(min(remaining, 0.05))
            return True


class Lockstep:
    """Gate frames on acknowledgements of the previous frame.

    With ``startup_wait_s``, until the consumer's first answer a frame before ``target_frame`` (the
    recording's target comes with that frame: the consumer cannot answer before it) waits only that
    long. Any other frame waits ``timeout_s`` (a consumer may take long to start, e.g. from ground
    truth). ``on_silence`` is called once, ``silence_s`` into the first unanswered full wait.
    """

    def __init__(self, acks: Acks, timeout_s: float, startup_wait_s: float | None = None,
                 silence_s: float = 1.0, on_silence: Callable[[], None] | None = None) -> None:
        self.acks = acks
        self.timeout_s = timeout_s
        self.startup_wait_s = startup_wait_s
        self.silence_s = silence_s
        self.on_silence = on_silence
        self.target_frame = -1
        self.pending: int | None = None
        self.timeouts: list[int] = []
        self.unanswered_at_startup = 0

    def _short_wait(self, pending: int) -> bool:
        return self.startup_wait_s is not None and not self.acks.any and pending < self.target_frame

    def before_frame(self, stopping: threading.Event) -> None:
        """Block until the previously released frame was acknowledged (or timed out)."""
        pending, self.pending = self.pending, None
        if pending is None:
            return
        if self._short_wait(pending):
            assert self.startup_wait_s is not None
            if not self.acks.wait(pending, self.startup_wait_s, stopping) and not stopping.is_set():
                self.unanswered_at_startup += 1
            return
        first = self.timeout_s
        if self.on_silence is not None and not self.acks.any:
            first = min(self.timeout_s, self.silence_s)
        if self.acks.wait(pending, first, stopping) or stopping.is_set():
            return
        if first < self.timeout_s:
            assert self.on_silence is not None
            self.on_silence()
            self.on_silence = None
            if self.acks.wait(pending, self.timeout_s - first, stopping) or stopping.is_set():
                return
        self.timeouts.append(pending)

    def released(self, frame_seq: int) -> None:
        self.pending = frame_seq


class Progress:
    """A line every ``every`` frames and a last one: how far, how fast, how long the tracker took.

    ``waited_s`` is the time the replay spent waiting for the tracker's answers (lockstep) or for
    the recording's own timing: the rest is reading and sending.
    """

    def __init__(self, total: int | None, every: int, start: float) -> None:
        self.total = total
        self.every = every
        self.start = start
        self.frames = 0
        self.waited_s = 0.0
        self._first_ns: int | None = None
        self._last_ns = 0

    def frame(self, stamp_ns: int, now: float) -> str | None:
        """Count a frame sent (``stamp_ns``: its capture stamp); the progress line when one is due."""
        self.frames += 1
        self._first_ns = stamp_ns if self._first_ns is None else min(self._first_ns, stamp_ns)
        self._last_ns = max(self._last_ns, stamp_ns)
        if self.every <= 0 or self.frames % self.every or self.frames == self.total:
            return None
        of = f"/{self.total} ({100 * self.frames / self.total:.0f} %)" if self.total else ""
        return f"frame {self.frames}{of} after {self._rate(now)}"

    @property
    def recorded_s(self) -> float:
        """The recording's length: from its first frame's capture stamp to its last (sim time for the
        simulator's frames, so a lockstep recording made on a loaded machine is not longer)."""
        return 0.0 if self._first_ns is None else (self._last_ns - self._first_ns) / 1e9

    def _rate(self, now: float) -> str:
        elapsed = max(now - self.start, 1e-9)
        return (f"{elapsed:.1f} s, {self.frames / elapsed:.1f} frames/s, "
                f"{self.waited_s:.1f} s of it waiting ({self.waited_s / elapsed:.0%})")

    def summary(self, now: float) -> str:
        elapsed = now - self.start
        ratio = f" ({elapsed / self.recorded_s:.2f}x its length)" if self.recorded_s > 0 else ""
        return (f"{self.frames} frames of a {self.recorded_s:.1f} s recording in {self._rate(now)}{ratio}")
