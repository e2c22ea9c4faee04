"""``monitor``: watch the services of one robot come and go and report their health.

Logs a line when a service's liveliness token appears or vanishes (a crashed or killed process
loses its token at once), a warning as soon as a service is judged hung (``shared.watchdog``:
its ``Health`` stopped, or its progress is stuck while its inputs arrive: a SIGSTOPped or hung
process keeps its token, so the token alone would still say "alive") and, every ``--period-s``
seconds, one status line per service from its latest ``Health``. Also the quickest way to check
that a deployment's endpoints are right.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence

from pydantic import BaseModel, ConfigDict, Field

from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime
from shared.schemas import Health
from shared.watchdog import HealthWatch, Status, WatchdogSettings

log = logging.getLogger("humanfollow.monitor")


class PeerTable:
    """Who is alive, their latest health and whether they hang, fed from bus callbacks."""

    def __init__(self, settings: WatchdogSettings | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._settings = settings or WatchdogSettings()
        self._clock = clock
        self._alive: dict[str, bool] = {}
        self._watches: dict[str, HealthWatch] = {}
        self._reported: dict[str, Status] = {}
        self._lock = threading.Lock()

    def on_alive(self, service: str, alive: bool) -> None:
        with self._lock:
            self._alive[service] = alive
        log.info("peer %s %s", service, "alive" if alive else "gone")

    def on_health(self, health: Health) -> None:
        now = self._clock()
        with self._lock:
            watch = self._watches.get(health.service)
            if watch is None:
                watch = self._watches[health.service] = HealthWatch(self._settings, now)
            watch.on_health(health, now)

    def check(self) -> None:
        """Log each service that turned hung, or recovered, since the last check."""
        now = self._clock()
        with self._lock:
            changes = []
            for name, watch in self._watches.items():
                verdict = watch.assess(now)
                before = self._reported.get(name)
                if verdict.status != before and (verdict.hung or before in ("silent", "stalled")):
                    changes.append((name, verdict.status, verdict.detail))
                self._reported[name] = verdict.status
        for name, status, detail in changes:
            if status in ("silent", "stalled"):
                log.warning("peer %s %s: %s", name, status, detail)
            else:
                log.info("peer %s %s again", name, status)

    def status_lines(self) -> list[str]:
        now = self._clock()
        with self._lock:
            names = sorted(set(self._alive) | set(self._watches))
            lines = []
            for name in names:
                watch = self._watches.get(name)
                alive = "alive" if self._alive.get(name) else "gone"
                health = watch.last if watch is not None else None
                if watch is None or health is None:
                    lines.append(f"{name}: {alive}, no health yet")
                    continue
                verdict = watch.assess(now)
                hung = f"{verdict.status.upper()} ({verdict.detail}), last " if verdict.hung else ""
                lines.append(f"{name}: {alive}, {hung}{health.state} in={health.frames_in} "
                             f"out={health.frames_out} dropped={health.dropped} rejected={health.rejected} "
                             f"progress={health.progress} inputs={health.inputs}")
        return lines


class MonitorSettings(BaseModel):
    """Which name the monitor has on the bus, how often it reports and when a peer counts as hung."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(default="monitor", pattern=r"^[a-z][a-z0-9_]*$", description="service name of this monitor")
    period_s: float = Field(default=5.0, gt=0.0, description="seconds between status reports")
    watchdog: WatchdogSettings = Field(default_factory=WatchdogSettings, description="when a peer is hung")


def _run(rt: ServiceRuntime, settings: MonitorSettings) -> None:
    table = PeerTable(settings.watchdog)
    with rt.bus.watch_alive(table.on_alive), rt.bus.subscribe(rt.keys.all_health, table.on_health):
        next_report = time.monotonic() + settings.period_s
        while rt.sleep(0.1):
            rt.tick()
            table.check()
            if time.monotonic() >= next_report:
                next_report += settings.period_s
                for line in table.status_lines():
                    log.info("status %s", line)


NODE = Node(
    name="monitor", summary="Watch the services of one robot come and go, judge whether they hang, report health.",
    settings=MonitorSettings, run=_run, inputs=(Input("all_health", "callback"),), reads_liveliness=True,
    instance_name="name",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
