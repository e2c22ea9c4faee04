"""Container healthcheck: is a service alive, reachable *and* working?

    python -m deploy.healthcheck tracker            # endpoints from HF_ZENOH_* (as in compose)
    python -m deploy.healthcheck tracker --connect tcp/127.0.0.1:7447 --mode client

Exit 0 when, within ``--timeout`` seconds, the service's liveliness token
(``humanfollow/<robot_id>/<service>/alive``) is declared *and* its ``Health`` over a
``--window`` of seconds is fresh and shows progress (``shared.watchdog``: not silent, not stalled
with inputs arriving); 1 otherwise (the reason is logged); 2 when no session could be opened.

Why both: Zenoh withdraws the token the moment the process dies or loses the router, so the
token proves the process is up and reachable through the router with the same robot id, which a
file written inside the container cannot. But a SIGSTOPped process keeps its token for seconds,
a hung loop keeps it for ever, and any client may declare one (a faked token): only a stream of
``Health`` whose ``progress`` moves shows that the service does its work. The price is a short
client session (about ``--window`` seconds) per check.
"""

from __future__ import annotations

import argparse
import logging
import threading
import time
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from shared.bus import BusError, ZenohBus
from shared.runtime import HEALTH_PERIOD_S
from shared.schemas import Health
from shared.settings import BusSettings, add_bus_arguments, bus_settings_from_args, configure_logging
from shared.watchdog import HealthWatch, WatchdogSettings

LOG = logging.getLogger("humanfollow.healthcheck")


class HealthcheckSettings(BaseModel):
    """What to check, read once in ``main``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    service: str = Field(description="service whose liveliness token and Health are checked")
    timeout_s: float = Field(3.0, gt=0, description="how long to wait for the token and a first Health")
    window_s: float = Field(3.5, gt=0, description="how long the Health stream is watched for progress "
                                                 "(longer than the watchdog's stall_s)")
    watchdog: WatchdogSettings = Field(WatchdogSettings(), description="when the Health says hung")


class Observation:
    """What a check saw of one service: its token and its ``Health`` (fed from bus threads)."""

    def __init__(self, service: str, settings: WatchdogSettings, now_s: float) -> None:
        self.service = service
        self.token = threading.Event()
        self.first_health = threading.Event()
        self.watch = HealthWatch(settings, now_s)
        self.received = 0
        self._lock = threading.Lock()

    def on_alive(self, name: str, alive: bool) -> None:
        if name == self.service and alive:
            self.token.set()

    def on_health(self, health: Health, now_s: float) -> None:
        if health.service != self.service:
            return
        with self._lock:
            self.watch.on_health(health, now_s)
            self.received += 1
        self.first_health.set()

    def verdict(self, now_s: float) -> tuple[bool, str]:
        """(healthy, why) from what was seen up to ``now_s``."""
        if not self.token.is_set():
            return False, "no liveliness token"
        with self._lock:
            if self.received == 0:
                return False, "liveliness token but no Health (a stopped or hung process, or a faked token)"
            if self.received < 2:
                return False, "liveliness token but a single Health in the window (stopping or stopped?)"
            assessment = self.watch.assess(now_s)
        if assessment.status != "alive":
            return False, f"{assessment.status}: {assessment.detail}"
        return True, "alive, fresh Health, progress"


def observe(bus: ZenohBus, settings: HealthcheckSettings) -> tuple[bool, str]:
    started = time.monotonic()
    seen = Observation(settings.service, settings.watchdog, started)
    with bus.watch_alive(seen.on_alive), \
            bus.subscribe(bus.keys.health(settings.service), lambda h: seen.on_health(h, time.monotonic())):
        if seen.token.wait(settings.timeout_s) and seen.first_health.wait(
                max(0.0, started + settings.timeout_s - time.monotonic())):
            time.sleep(max(settings.window_s, 2 * HEALTH_PERIOD_S))
    return seen.verdict(time.monotonic())


def check(settings: HealthcheckSettings, bus_settings: BusSettings) -> int:
    try:
        bus = ZenohBus(bus_settings)
    except BusError as error:
        LOG.error("%s", error)
        return 2
    with bus:
        healthy, why = observe(bus, settings)
    if healthy:
        LOG.info("%s is %s", settings.service, why)
        return 0
    LOG.error("%s is not healthy on %s: %s", settings.service,
              ", ".join(bus_settings.connect) or "the local network", why)
    return 1


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="healthcheck", description=__doc__.splitlines()[0])
    parser.add_argument("service", help="service name, e.g. tracker")
    parser.add_argument("--timeout", type=float, default=3.0,
                        help="seconds to wait for the token and the first Health (default 3)")
    parser.add_argument("--window", type=float, default=3.5,
                        help="seconds of Health watched for progress (default 3.5)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    bus_settings = bus_settings_from_args(args)
    configure_logging(bus_settings.log_level, "healthcheck")
    return check(HealthcheckSettings(service=args.service, timeout_s=args.timeout, window_s=args.window),
                 bus_settings)


if __name__ == "__main__":
    raise SystemExit(main())
