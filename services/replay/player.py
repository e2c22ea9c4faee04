"""Replay timing, independent of the bus: when each recorded message is released.

``OriginalTiming`` reproduces the receive-time gaps of the recording (divided by ``rate``;
rate 0 = no waiting). ``Lockstep`` releases a frame only once the consumer acknowledged the
previous frame (a ``TargetTrack`` whose ``frame_seq`` is that frame's ``seq``, or any later
one) or ``timeout_s`` passed; non-frame messages go out immediately, in recorded order.
Until it is engaged (the consumer's first answer, or a target sent to it) a frame waits only
``startup_wait_s``: a tracker without a target answers nothing, as the simulator's lockstep has it.
"""

from __future__ import annotations

import threading
import time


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
    """Gate frames on acknowledgements of the previous frame."""

    def __init__(self, acks: Acks, timeout_s: float, startup_wait_s: float | None = None) -> None:
        self.acks = acks
        self.timeout_s = timeout_s
        self.startup_wait_s = timeout_s if startup_wait_s is None else startup_wait_s
        self.pending: int | None = None
        self.timeouts: list[int] = []
        self.unanswered_at_startup = 0
        self._engaged = startup_wait_s is None  # without a startup wait: the full timeout from the start

    @property
    def engaged(self) -> bool:
        self._engaged = self._engaged or self.acks.any
        return self._engaged

    def engage(self) -> None:
        """The consumer was given a target: from now on wait the full ``timeout_s`` (its start may be slow)."""
        self._engaged = True

    def before_frame(self, stopping: threading.Event) -> None:
        """Block until the previously released frame was acknowledged (or timed out)."""
        if self.pending is not None:
            engaged = self.engaged
            acked = self.acks.wait(self.pending, self.timeout_s if engaged else self.startup_wait_s, stopping)
            if not acked and not stopping.is_set():
                if engaged:
                    self.timeouts.append(self.pending)
                else:
                    self.unanswered_at_startup += 1
        self.pending = None

    def released(self, frame_seq: int) -> None:
        self.pending = frame_seq
