"""Two services as separate processes over a real Zenoh session."""

from __future__ import annotations

import time

import pytest

from shared.bus import ZenohBus
from shared.schemas import VelocityCommand
from shared.settings import BusSettings
from tests.procs import ServiceProcess

pytestmark = pytest.mark.integration


def test_peers_exchange_health_and_see_each_other_die(free_port: int) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    with ServiceProcess("services.monitor", "--name", "alpha", "--period-s", "0.5",
                        "--listen", endpoint) as alpha:
        alpha.wait_for(r"alpha: running", 20)
        with ServiceProcess("services.monitor", "--name", "beta", "--period-s", "0.5",
                            "--connect", endpoint) as beta:
            alpha.wait_for(r"peer beta alive", 20)
            beta.wait_for(r"peer alpha alive", 20)
            # typed Health messages cross in both directions
            alpha.wait_for(r"status beta: alive, running in=0", 10)
            beta.wait_for(r"status alpha: alive, running", 10)
            killed = time.monotonic()
            beta.kill()
            gone = alpha.wait_for(r"peer beta gone", 5, after=killed)
            assert gone - killed < 1.0
        assert alpha.terminate() < 2.0
        assert alpha.process.returncode == 0


def test_sigterm_stops_a_service_within_two_seconds(free_port: int) -> None:
    with ServiceProcess("services.monitor", "--listen", f"tcp/127.0.0.1:{free_port}") as proc:
        proc.wait_for(r"monitor: running", 20)
        assert proc.terminate() < 2.0
        assert proc.process.returncode == 0
        proc.wait_for(r"received SIGTERM", 1)


def test_first_message_is_not_lost_when_waiting_for_a_match(free_port: int) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    with ZenohBus(BusSettings(listen=(endpoint,))) as listener, \
            ZenohBus(BusSettings(connect=(endpoint,))) as talker, talker.publisher(talker.keys.cmd_vel) as publisher:
        with listener.queue(listener.keys.cmd_vel) as inbox:
            assert publisher.wait_for_subscribers(5.0)
            publisher.put(VelocityCommand(stamp_ns=1, seq=1, linear=0.0, angular=0.0,
                                          reason="stopped-stale"))
            first = inbox.get(5.0)
        assert first is not None and first.seq == 1
