"""``monitor``: watch the services of one robot come and go and report their health.

Logs a line when a service's liveliness token appears or vanishes (a crashed or killed process
loses its token at once) and, every ``--period`` seconds, one status line per service from its
latest ``Health``. Also the quickest way to check that a deployment's endpoints are right.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time

from shared.runtime import ServiceRuntime
from shared.schemas import Health
from shared.settings import add_bus_arguments, bus_settings_from_args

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="monitor", description=__doc__.splitlines()[0])
    parser.add_argument("--name", default="monitor", help="service name of this monitor")
    parser.add_argument("--period", type=float, default=5.0, help="seconds between status reports")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    table = PeerTable()
    with ServiceRuntime(args.name, bus_settings_from_args(args)) as rt, \
            rt.bus.watch_alive(table.on_alive), rt.bus.subscribe(rt.keys.all_health, table.on_health):
        next_report = time.monotonic() + args.period
        while rt.sleep(0.1):
            if time.monotonic() >= next_report:
                next_report += args.period
                for line in table.status_lines():
                    log.info("status %s", line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
