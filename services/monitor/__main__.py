"""``monitor``: watch the services of one robot come and go and report their health.

Logs a line when a service's liveliness token appears or vanishes (a crashed or killed process
loses its token at once) and, every ``--period-s`` seconds, one status line per service from its
latest ``Health``. Also the quickest way to check that a deployment's endpoints are right.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime
from shared.schemas import Health

log = logging.getLogger("humanfollow.monitor")


class PeerTable:
    """Who is alive and their latest health, fed from bus callbacks."""

    def __init__(self) -> None:
        self._alive: dict[str, bool] = {}
        self._health: dict[str, Health] = {}
        self._lock = threading.Lock()

    def on_alive(self, service: str, alive: bool) -> None:
        with self._lock:
            self._alive[service] = alive
        log.info("peer %s %s", service, "alive" if alive else "gone")

    def on_health(self, health: Health) -> None:
        with self._lock:
            self._health[health.service] = health

    def status_lines(self) -> list[str]:
        with self._lock:
            names = sorted(set(self._alive) | set(self._health))
            lines = []
            for name in names:
                health = self._health.get(name)
                alive = "alive" if self._alive.get(name) else "gone"
                counts = (f"{health.state} in={health.frames_in} out={health.frames_out} "
                          f"dropped={health.dropped} rejected={health.rejected}"
                          if health else "no health yet")
                lines.append(f"{name}: {alive}, {counts}")
        return lines


class MonitorSettings(BaseModel):
    """Which name the monitor has on the bus and how often it reports."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(default="monitor", pattern=r"^[a-z][a-z0-9_]*$", description="service name of this monitor")
    period_s: float = Field(default=5.0, gt=0.0, description="seconds between status reports")


def _run(rt: ServiceRuntime, settings: MonitorSettings) -> None:
    table = PeerTable()
    with rt.bus.watch_alive(table.on_alive), rt.bus.subscribe(rt.keys.all_health, table.on_health):
        next_report = time.monotonic() + settings.period_s
        while rt.sleep(0.1):
            if time.monotonic() >= next_report:
                next_report += settings.period_s
                for line in table.status_lines():
                    log.info("status %s", line)


NODE = Node(
    name="monitor", summary="Watch the services of one robot come and go and report their health.",
    settings=MonitorSettings, run=_run, inputs=(Input("all_health", "callback"),), reads_liveliness=True,
    instance_name="name",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
