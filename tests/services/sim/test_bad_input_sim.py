"""Bad input on the command key of the simulated base: only motion's plausible commands move it.

While a "motion" answers every frame with one plausible command (its own sequence), an intruder
sends garbage, truncations, NaN/inf (undecodable), schema-valid commands of 1e9 and 1e308 m/s or
7 rad/s, a second sequence interleaved with motion's, and a sequence far ahead. The base must
receive nothing outside its limits and nothing of the intruder's, and the simulator must count
every refusal in its Health counters by kind.
"""

from __future__ import annotations

import math
import threading

import pytest

from services.sim.service import SimServiceSettings, run
from services.sim.simulation import Simulation
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import RGBDFrame, VelocityCommand
from tests.services.bad_input import undecodable

MOTION_SPEED = 0.5
INTRUDER_SPEED = 1.1      # within the limits: only the source rule can refuse it


def command(seq: int, linear: float, angular: float = 0.0) -> VelocityCommand:
    return VelocityCommand(stamp_ns=seq, seq=seq, linear=linear, angular=angular, reason="following")


def test_only_motions_plausible_commands_reach_the_base(monkeypatch: pytest.MonkeyPatch) -> None:
    received: list[tuple[float, float]] = []
    original = Simulation.command

    def spy(self: Simulation, linear: float, angular: float) -> None:
        received.append((linear, angular))
        original(self, linear, angular)

    monkeypatch.setattr(Simulation, "command", spy)
    bus = MemoryBus()
    counters = Counters()
    motion = bus.publisher(bus.keys.cmd_vel)
    bad_payloads = undecodable(command(1, 0.1), "linear", "angular")
    sent = {"undecodable": 0, "command-over-limit": 0, "second-source": 0}

    def on_frame(frame: RGBDFrame) -> None:
        k = frame.seq
        if 20 <= k < 40 and k % 2 == 0:        # motion's own commands go out of limits for a while
            motion.put(command(k + 1, 1e9 if k % 4 else 1e308))
            sent["command-over-limit"] += 1
        elif k == 41:
            motion.put(command(k + 1, MOTION_SPEED, angular=7.0))
            sent["command-over-limit"] += 1
        else:
            motion.put(command(k + 1, MOTION_SPEED))
        if k < len(bad_payloads):
            bus.put_raw(bus.keys.cmd_vel.key, bad_payloads[k])
            sent["undecodable"] += 1
        if 60 <= k < 90:                       # an intruder counting from 1, interleaved with motion
            motion.put(command(k - 59, INTRUDER_SPEED))
            sent["second-source"] += 1
        if k == 95:
            motion.put(command(10**12, INTRUDER_SPEED))
            sent["second-source"] += 1

    with bus.subscribe(bus.keys.frames, on_frame):
        run(bus, SimServiceSettings(scenario="turn_and_fast", pacing="fast", duration_s=4.0), threading.Event(),
            counters)
    limits = SimServiceSettings().command_guard.limits
    assert received and all(math.isfinite(v) and math.isfinite(w) for v, w in received)
    assert all(-limits.max_reverse_mps <= v <= limits.max_linear_mps and abs(w) <= limits.max_angular_rps
               for v, w in received)
    assert all(v != INTRUDER_SPEED for v, _ in received)
    assert sum(1 for v, _ in received if v == MOTION_SPEED) > 40          # motion drove it the rest of the time
    assert bus.rejected == sent["undecodable"]
    assert dict(counters.rejected_kinds) == {"command-over-limit": sent["command-over-limit"],
                                             "second-source": sent["second-source"]}
    assert counters.rejected == sent["command-over-limit"] + sent["second-source"]
