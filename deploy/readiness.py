"""Wait until services are up on the bus before starting the source that feeds them.

A frame source that starts first (the simulator, a replay) would publish its first frames, and
re-id its only initial target, before the tracker listens. The launcher therefore starts the
``ends_launch`` source last and only once every other service has declared its liveliness token.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable

from shared.bus import BusError, ZenohBus
from shared.settings import BusSettings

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
