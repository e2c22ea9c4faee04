"""Is a service alive? Judged from its ``Health`` stream, not from its liveliness token alone.

A liveliness token lives as long as the process's Zenoh session: a SIGSTOPped process keeps it
for seconds, a hung loop keeps it for ever, and anyone may declare one. ``Health`` comes from a
thread of the service's runtime (``shared.runtime``), every ``HEALTH_PERIOD_S``, and carries two
counters: ``progress`` (advanced only by the service's own loop) and ``inputs`` (advanced by the
bus as messages arrive). So, per service:

* no ``Health`` for ``health_timeout_s`` -> **silent** (stopped, dead, or cut off);
* ``progress`` unchanged for ``stall_s`` (or the ``allowance_s`` of a long step the service
  announced, e.g. a tracker initialisation) while at least ``min_stalled_inputs`` inputs arrived
  -> **stalled** (the loop hangs; its health thread still talks);
* otherwise **alive** (or **starting** before its first ``Health``, **stopping** after its last).

``HealthWatch`` judges one service; ``Watchdog`` the services of one launch and their router:
when every service that has reported goes silent at once, the router is the one that hangs.
Pure: the caller passes the receive times (seconds on one monotonic clock).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from shared.schemas import Health

Status = Literal["starting", "alive", "silent", "stalled", "stopping"]
ROUTER = "router"
LOG = logging.getLogger("launcher")


class WatchdogSettings(BaseModel):
    """When a service counts as hung."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    health_timeout_s: float = Field(
        default=0.8, gt=0.0, description="no Health this long -> silent, s (Health comes every 0.25 s; at 1.0 s a "
        "SIGSTOPped service was restarted 2.08-2.10 s after the signal on a loaded 2-core machine, over the 2 s goal)")
    stall_s: float = Field(
        default=1.5, gt=0.0,
        description="progress unchanged this long while inputs arrive -> stalled, s (restart within the 2 s "
                    "goal; a loop step longer than this must be announced as a long step, as the tracker's "
                    "initialisation is)")
    startup_stall_s: float = Field(
        default=20.0, gt=0.0,
        description="the same for a loop that has not turned once yet (progress 0: imports, models, set-up), s; "
                    "at load 28 on 2 cores the simulator's set-up took over 3 s and was killed as stalled")
    min_stalled_inputs: int = Field(
        default=3, ge=1, description="inputs that must arrive without progress before a loop counts as stalled")
    first_health_s: float = Field(
        default=60.0, gt=0.0, description="a started process must publish its first Health within this, s")
    router_timeout_s: float = Field(
        default=1.2, gt=0.0, description="no Health from any service this long -> the router hangs, s (1.5 s "
        "restarted a SIGSTOPped router 2.08 s after the signal, over the 2 s goal)")
    reconnect_grace_s: float = Field(
        default=3.0, gt=0.0,
        description="after a restarted router passes the first Health, time the others get to report again, s")
    many_silent_at_once: int = Field(
        default=3, ge=2,
        description="this many services falling silent in one check is taken for a starved machine, not for as "
                    "many hangs: they get one more health_timeout_s before any is restarted. Session 10's fault "
                    "suite: while a restarted tracker loaded the 2-core machine (load 14), re-id, motion, the "
                    "recorder and the viewer were SIGKILLed in the same check (motion's commands were 120-390 ms "
                    "late, not stopped), and the four restarts cost the test its 5 s goal")


@dataclass(frozen=True)
class Assessment:
    status: Status
    detail: str = ""

    @property
    def hung(self) -> bool:
        return self.status in ("silent", "stalled")


class HealthWatch:
    """One service's ``Health`` as received by a watcher, since ``started_s``."""

    def __init__(self, settings: WatchdogSettings, started_s: float) -> None:
        self.settings = settings
        self.started_s = started_s
        self.last: Health | None = None
        self.last_s = started_s
        self._progress_since_s = started_s
        self._inputs_at_progress = 0
        self._grace_until_s = -float("inf")

    def on_health(self, health: Health, now_s: float) -> None:
        last = self.last
        restarted = last is not None and health.seq < last.seq  # a new process under the same name
        if last is None or restarted or health.progress != last.progress:
            self._progress_since_s, self._inputs_at_progress = now_s, health.inputs
        self.last, self.last_s = health, now_s

    def grace(self, now_s: float, seconds: float) -> None:
        """Judge nothing for ``seconds`` (the bus between us and the service was restarted)."""
        self._grace_until_s = now_s + seconds
        self.last_s = max(self.last_s, now_s)
        self._progress_since_s = max(self._progress_since_s, now_s)

    def assess(self, now_s: float) -> Assessment:
        s, last = self.settings, self.last
        if now_s < self._grace_until_s:
            return Assessment("starting" if last is None else "alive", "reconnecting")
        if last is None:
            waited = now_s - self.started_s
            if waited > s.first_health_s:
                return Assessment("silent", f"no Health {waited:.1f} s after its start")
            return Assessment("starting", "no Health yet")
        if last.state == "stopping":
            return Assessment("stopping")
        silent = now_s - self.last_s
        if silent > s.health_timeout_s:
            return Assessment("silent", f"no Health for {silent:.1f} s")
        stuck = now_s - self._progress_since_s
        arrived = last.inputs - self._inputs_at_progress
        limit = s.startup_stall_s if last.progress == 0 else s.stall_s
        if stuck > max(limit, last.allowance_s) and arrived >= s.min_stalled_inputs:
            return Assessment("stalled", f"progress stuck at {last.progress} for {stuck:.1f} s "
                                         f"while {arrived} inputs arrived")
        return Assessment("alive")


class Watchdog:
    """The watched services of one launch; thread-safe (``on_health`` runs on a bus thread)."""

    def __init__(self, settings: WatchdogSettings | None = None) -> None:
        self.settings = settings or WatchdogSettings()
        self._watches: dict[str, HealthWatch] = {}
        self._condemned: set[str] = set()
        self._grace_until_s = -float("inf")
        self._many_silent_grace_over_s = -float("inf")  # one such grace, then the silent ones are judged
        self._router_started_s: float | None = None  # a restarted router no Health has passed yet
        self._lock = threading.Lock()

    def started(self, service: str, now_s: float) -> None:
        """A new process of ``service`` was started (the router: ``ROUTER``)."""
        with self._lock:
            self._condemned.discard(service)
            if service == ROUTER:
                self._router_started_s = now_s  # nothing is judged until Health flows again
            else:
                self._watches[service] = HealthWatch(self.settings, now_s)

    def pause(self, now_s: float, seconds: float) -> None:
        """Judge nothing for ``seconds``: the watcher itself was not scheduled (a starved machine
        delays every Health at once, which would look like a hung router)."""
        with self._lock:
            self._grace_all(now_s, seconds)

    def _grace_all(self, now_s: float, seconds: float) -> None:
        self._grace_until_s = max(self._grace_until_s, now_s + seconds)
        for watch in self._watches.values():
            watch.grace(now_s, seconds)

    def on_health(self, health: Health, now_s: float) -> None:
        with self._lock:
            watch = self._watches.get(health.service)
            if watch is None:
                return
            if self._router_started_s is not None:  # the first Health through the new router
                self._router_started_s = None
                self._grace_all(now_s, self.settings.reconnect_grace_s)
            watch.on_health(health, now_s)

    def assess(self, service: str, now_s: float) -> Assessment:
        with self._lock:
            watch = self._watches.get(service)
            return Assessment("starting", "not started") if watch is None else watch.assess(now_s)

    def hung(self, now_s: float, running: Iterable[str]) -> list[tuple[str, str]]:
        """The (service, why) to restart now among the ``running`` ones, each once per process.

        When no running service that has reported (two or more) was heard for
        ``router_timeout_s``, the router hangs: only ``ROUTER`` is returned then. After the
        router's restart nothing is judged until a Health comes through it again (then every
        service gets ``reconnect_grace_s``), or ``first_health_s`` passed without one.
        """
        with self._lock:
            if ROUTER in self._condemned:
                return []  # its restart gives every service a grace period; judge them after it
            if self._router_started_s is not None:
                waited = now_s - self._router_started_s
                if waited <= self.settings.first_health_s:
                    return []
                self._condemned.add(ROUTER)
                return [(ROUTER, f"no service reconnected {waited:.0f} s after its start")]
            if now_s < self._grace_until_s:
                return []
            watched = {name: self._watches[name] for name in running if name in self._watches}
            verdicts = {name: watch.assess(now_s) for name, watch in watched.items()}
            reported = [name for name, watch in watched.items() if watch.last is not None]
            newest_s = max((watched[name].last_s for name in reported), default=-float("inf"))
            if len(reported) >= 2 and now_s - newest_s > self.settings.router_timeout_s:
                self._condemned.add(ROUTER)
                return [(ROUTER, f"no Health from any of {', '.join(sorted(reported))} for "
                                 f"{now_s - newest_s:.1f} s")]
            # A silent service is to blame only while the others' Health still comes through:
            # when the router stops, each one falls silent at its own moment, a period apart.
            bus_works = len(reported) < 2 or now_s - newest_s <= self.settings.health_timeout_s / 2
            out = [(name, verdict.detail) for name, verdict in verdicts.items()
                   if verdict.hung and name not in self._condemned
                   and (verdict.status == "stalled" or bus_works)]
            silent = [name for name, _ in out if verdicts[name].status == "silent"]
            if len(silent) >= self.settings.many_silent_at_once and now_s >= self._many_silent_grace_over_s:
                grace = self.settings.health_timeout_s
                for name in silent:
                    watched[name].grace(now_s, grace)
                self._many_silent_grace_over_s = now_s + 2 * grace   # still silent after it: restarted
                LOG.warning("%s fell silent at once: a starved machine rather than %d hangs; judging them "
                            "again in %.1f s", ", ".join(sorted(silent)), len(silent), grace)
                out = [(name, detail) for name, detail in out if name not in silent]
            self._condemned.update(name for name, _ in out)
            return out
