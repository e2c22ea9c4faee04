"""The simulated base's deadman (shared.deadman in services.sim.service), on the in-memory bus:
the base stops by itself when motion's commands stop or motion's liveliness token goes."""

from __future__ import annotations

import logging
import threading
import time

import pytest

from services.sim.service import SimServiceSettings, run
from shared.membus import MemoryBus
from shared.schemas import GroundTruth, VelocityCommand
from tests.services.sim.sim_studio import LOW_RES


class Stamped(logging.Handler):
    """Keeps (monotonic time, message) of every record."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[tuple[float, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((time.monotonic(), record.getMessage()))


def _drive_then_fail(bus: MemoryBus, drive_s: float, drop_token: bool, sim_running: threading.Event,
                     motion_done: threading.Event, done: threading.Event) -> list[float]:
    """Motion: token up, 0.5 m/s at 20 Hz for ``drive_s`` once the simulator runs, then silence
    (and the token gone)."""
    ended: list[float] = []
    token = bus.alive("motion")
    sim_running.wait(30.0)
    with bus.publisher(bus.keys.cmd_vel) as commands:
        start = time.monotonic()
        seq = 0
        while time.monotonic() - start < drive_s:
            seq += 1
            commands.put(VelocityCommand(stamp_ns=seq, seq=seq, linear=0.5, angular=0.0, reason="following"))
            time.sleep(0.05)
    ended.append(time.monotonic())
    motion_done.set()
    if drop_token:
        token.close()
    done.wait(5.0)
    token.close()
    return ended


@pytest.mark.parametrize(("drop_token", "block", "message", "within_s"), [
    (False, False, "no command from motion for", 0.3 + 0.1),   # timeout + a frame + scheduling
    (True, False, "motion's liveliness token went", 0.1),
    (False, True, "no command from motion for", 0.3 + 0.1),    # the loop blocked in a put meanwhile
])
def test_the_base_stops_by_itself(drop_token: bool, block: bool, message: str, within_s: float) -> None:
    bus = MemoryBus()
    truths: list[GroundTruth] = []
    handler = Stamped()
    logger = logging.getLogger("humanfollow.sim")
    logger.addHandler(handler)
    done, sim_running, motion_done = threading.Event(), threading.Event(), threading.Event()
    ended: list[float] = []
    motion = threading.Thread(target=lambda: ended.extend(
        _drive_then_fail(bus, 0.8, drop_token, sim_running, motion_done, done)))

    blocked: list[float] = []

    def on_truth(truth: GroundTruth) -> None:   # runs inside the simulator's put (in-memory bus)
        truths.append(truth)
        sim_running.set()
        if block and motion_done.is_set() and not blocked:
            blocked.append(time.monotonic())
            time.sleep(1.0)                      # a put that blocks, as to a stopped router

    try:
        with bus.subscribe(bus.keys.ground_truth, on_truth):
            motion.start()
            settings = SimServiceSettings(scenario="turn_and_fast", pacing="realtime", duration_s=2.4, sim=LOW_RES)
            run(bus, settings, threading.Event())
    finally:
        done.set()
        motion.join(5.0)
        logger.removeHandler(handler)
    every_trip = [(t, text) for t, text in handler.records if text.startswith("deadman:")]
    # A trip while the test's motion thread was itself starved for 0.3 s is the deadman doing its
    # job (seen on a loaded CI machine); the one that counts is the first after motion failed.
    trips = [(t, text) for t, text in every_trip if t >= ended[0] - 0.05]
    assert len(trips) == 1 and message in trips[0][1], every_trip
    assert -0.05 <= trips[0][0] - ended[0] <= within_s, f"tripped {trips[0][0] - ended[0]:.3f} s after motion failed"
    assert not block or blocked, "the loop never blocked"
    xs = [t.robot.x for t in truths if t.robot is not None]
    assert xs[-1] > 0.01                                 # it did drive while commanded
    assert xs[-1] == pytest.approx(xs[-4], abs=1e-9)     # and stands still at the end
