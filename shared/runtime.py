"""The life of a service process: bus session, signals, liveliness, health.

    with ServiceRuntime("tracker", bus_settings) as rt:
        while not rt.stopping.is_set():
            ...

Entering opens the bus (a ``ZenohBus`` unless one is given, e.g. a ``MemoryBus`` in tests),
turns SIGTERM and SIGINT into ``rt.stopping``, declares the liveliness token and publishes
``Health`` every ``health_period`` seconds from ``rt.counters``. Leaving closes all of it, so a
stopped service never leaves a session open (which would hang the interpreter at exit).
"""

from __future__ import annotations

import collections
import logging
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, Literal

from shared.bus import ZenohBus
from shared.membus import MemoryBus
from shared.node import DeclaredBus, Node
from shared.schemas import Health
from shared.settings import BusSettings, configure_logging

log = logging.getLogger("humanfollow.runtime")

GIL_SWITCH_INTERVAL_S = 0.001
"""Zenoh callbacks wait for the GIL; a busy compute loop would delay them by the default 5 ms."""

HEALTH_PERIOD_S = 0.25
"""Seconds between two ``Health`` of a service: a watchdog (``shared.watchdog``) that allows a few
missing ones still finds a hung service well within two seconds."""

HealthState = Literal["starting", "running", "degraded", "stopping"]


@dataclass
class Counters:
    """Frame counters reported in ``Health``; the service loop (and only it) advances them.

    ``progress`` counts loop turns whose work is none of the frame counters (see ``tick``).
    ``rejected_kinds`` splits ``rejected`` by the kind of fault (``shared.plausibility``), so a
    monitor can tell a flood of tiny boxes from a stale stream; ``Health.detail`` lists it.
    """

    frames_in: int = 0
    frames_out: int = 0
    dropped: int = 0
    rejected: int = 0
    progress: int = 0
    rejected_kinds: collections.Counter[str] = field(default_factory=collections.Counter)

    @property
    def work(self) -> int:
        """Everything the loop has done: the ``progress`` of ``Health``."""
        return self.frames_in + self.frames_out + self.dropped + self.rejected + self.progress


class StopFlag(threading.Event):
    """``rt.stopping``. Every service loop checks it once per turn on the main thread, so those
    checks count as progress: a loop that waits for input with a timeout still shows it turns,
    a hung one (deadlock, endless computation, blocked call) does not. Checks from other threads
    (the health thread, bus callbacks) do not count."""

    def __init__(self) -> None:
        super().__init__()
        self.turns = 0
        self._main = threading.main_thread()

    def is_set(self) -> bool:
        if threading.current_thread() is self._main:
            self.turns += 1
        return super().is_set()

    def wait(self, timeout: float | None = None) -> bool:
        if threading.current_thread() is self._main:
            self.turns += 1
        return super().wait(timeout)


def rejection_summary(counters: Counters, undecodable: int = 0) -> str:
    """``rejected box-too-small=3 undecodable=1``, or "" when nothing was rejected."""
    kinds = dict(sorted(counters.rejected_kinds.items()))
    if undecodable:
        kinds["undecodable"] = undecodable
    return "rejected " + " ".join(f"{kind}={n}" for kind, n in kinds.items()) if kinds else ""


class ServiceRuntime:
    def __init__(self, name: str, settings: BusSettings, *, bus: ZenohBus | MemoryBus | None = None,
                 health_period: float = HEALTH_PERIOD_S, handle_signals: bool = True,
                 node: Node[Any] | None = None) -> None:
        self.name = name
        self.settings = settings
        self.counters = Counters()
        self.stopping = StopFlag()
        self._allowance_s = 0.0
        self._given_bus = bus
        self._health_period = health_period
        self._handle_signals = handle_signals
        self._state: HealthState = "starting"
        self._detail = ""
        self._stack = ExitStack()
        self._seq = 0
        self._node = node
        self.bus: ZenohBus | MemoryBus

    @property
    def keys(self):  # noqa: ANN201 - shared.keys.Keys, typed through the bus
        return self.bus.keys

    def set_state(self, state: HealthState, detail: str = "") -> None:
        """Change the reported state; logged when it changes."""
        if (state, detail) != (self._state, self._detail):
            log.info("%s: %s%s", self.name, state, f" ({detail})" if detail else "")
        self._state, self._detail = state, detail

    def tick(self) -> None:
        """Count one turn of a loop whose work the frame counters do not show (the watchdog's
        sign that the loop still runs)."""
        self.counters.progress += 1

    @contextmanager
    def long_step(self, budget_s: float) -> Iterator[None]:
        """Tell watchdogs that the loop may show no progress for up to ``budget_s`` (one long,
        legitimate computation such as a tracker initialisation); longer still counts as hung."""
        self._allowance_s = budget_s
        try:
            yield
        finally:
            self._allowance_s = 0.0
            self.tick()

    def sleep(self, seconds: float) -> bool:
        """Wait ``seconds`` unless stopping; True if the service should go on."""
        return not self.stopping.wait(seconds)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        log.info("%s: received %s, stopping", self.name, signal.Signals(signum).name)
        self.stopping.set()

    def _install_signals(self) -> None:
        if not self._handle_signals or threading.current_thread() is not threading.main_thread():
            return
        for signum in (signal.SIGTERM, signal.SIGINT):
            previous = signal.signal(signum, self._on_signal)
            self._stack.callback(signal.signal, signum, previous)

    def health(self) -> Health:
        self._seq += 1
        rejected = self.counters.rejected + self.bus.rejected
        summary = rejection_summary(self.counters, self.bus.rejected)
        detail = "; ".join(part for part in (self._detail, summary) if part)
        return Health(stamp_ns=time.time_ns(), seq=self._seq, service=self.name, state=self._state,
                      frames_in=self.counters.frames_in, frames_out=self.counters.frames_out,
                      dropped=self.counters.dropped, rejected=rejected, detail=detail,
                      progress=self.counters.work + self.stopping.turns, inputs=self.bus.delivered,
                      allowance_s=self._allowance_s)

    def _health_loop(self) -> None:
        with self.bus.publisher(self.bus.keys.health(self.name)) as publisher:
            while True:
                publisher.put(self.health())
                if self.stopping.wait(self._health_period):
                    break
            self.set_state("stopping")
            publisher.put(self.health())

    def __enter__(self) -> ServiceRuntime:
        if self._given_bus is None:
            configure_logging(self.settings.log_level, self.name)
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        self._install_signals()
        try:
            self.bus = self._given_bus or self._stack.enter_context(ZenohBus(self.settings))
            if self._node is not None:  # the node may use only the keys it declared
                self.bus = DeclaredBus(self.bus, self._node)  # type: ignore[assignment]
            self._stack.enter_context(self.bus.alive(self.name))
            health = threading.Thread(target=self._health_loop, name=f"{self.name}-health", daemon=True)
            health.start()
            self._stack.callback(health.join, 2.0)
            self._stack.callback(self.stopping.set)
        except BaseException:
            self._stack.close()
            raise
        self.set_state("running")
        return self

    def __exit__(self, *exc: object) -> None:
        self.stopping.set()
        self._stack.close()
        log.info("%s: stopped", self.name)
