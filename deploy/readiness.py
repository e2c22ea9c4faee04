"""What the launcher learns from the bus: services coming up, and their health.

A frame source that starts first (the simulator, a replay) would publish its first frames, and
re-id its only initial target, before the tracker listens. The launcher therefore starts the
``ends_launch`` source last and only once every other service has declared its liveliness token.

While it supervises, the launcher's own client session feeds every service's ``Health`` to the
watchdog (``shared.watchdog``) that tells the supervisor which process hangs.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager

from shared.bus import BusError, ZenohBus
from shared.schemas import Health
from shared.settings import BusSettings
from shared.watchdog import Watchdog

LOG = logging.getLogger("launcher")


def wait_until_alive(bus_settings: BusSettings, services: Iterable[str], timeout_s: float,
                     stop: threading.Event) -> bool:
    """True when every one of ``services`` has a liveliness token; False on timeout or stop."""
    waiting = set(services)
    changed = threading.Condition()

    def on_alive(service: str, alive: bool) -> None:
        with changed:
            if alive:
                waiting.discard(service)
            changed.notify_all()

    try:
        with ZenohBus(bus_settings) as bus, bus.watch_alive(on_alive), changed:
            ready = changed.wait_for(lambda: not waiting or stop.is_set(), timeout_s)
    except BusError as error:
        LOG.warning("cannot watch the services come up: %s", error)
        return False
    if waiting:
        LOG.warning("%s not up after %.0f s; starting the source anyway",
                    ", ".join(sorted(waiting)), timeout_s)
    return bool(ready) and not waiting


@contextmanager
def health_feed(bus_settings: BusSettings, watchdog: Watchdog) -> Iterator[bool]:
    """Feed every service's ``Health`` to ``watchdog`` while open; yields False (and feeds
    nothing) when no session could be opened."""
    def on_health(health: Health) -> None:
        watchdog.on_health(health, time.monotonic())

    try:
        bus = ZenohBus(bus_settings)
    except BusError as error:
        LOG.warning("no watchdog (cannot watch the services' health): %s", error)
        yield False
        return
    with bus, bus.subscribe(bus.keys.all_health, on_health):
        yield True
