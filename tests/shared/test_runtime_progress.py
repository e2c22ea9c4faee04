"""What ServiceRuntime puts in Health for watchdogs: progress from the main loop's turns and its
counters, inputs from the bus, the allowance of an announced long step."""

from __future__ import annotations

import threading
import time

from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Health
from shared.settings import BusSettings


def test_progress_counts_main_loop_turns_and_counters_not_other_threads_and_inputs_count_deliveries() -> None:
    bus = MemoryBus()
    seen: list[Health] = []
    with bus.subscribe(bus.keys.health("probe"), seen.append), \
            ServiceRuntime("probe", BusSettings(), bus=bus, health_period=0.02, handle_signals=False) as rt, \
            bus.queue(bus.keys.cmd_vel) as _inputs:
        before = rt.health()
        other = threading.Thread(target=lambda: [rt.stopping.is_set() for _ in range(1000)])
        other.start()
        other.join()
        assert rt.health().progress == before.progress                      # another thread's checks
        for _ in range(10):
            rt.stopping.is_set()                                             # ten loop turns
        rt.counters.frames_in += 3
        rt.tick()
        assert rt.health().progress == before.progress + 10 + 3 + 1
        for _ in range(4):
            bus.put_raw(bus.keys.cmd_vel.key, b"garbage")                    # delivered, then rejected
        assert rt.health().inputs == before.inputs + 4
        with rt.long_step(7.5):
            assert rt.health().allowance_s == 7.5
        assert rt.health().allowance_s == 0.0
        time.sleep(0.1)
    assert seen and seen[-1].state == "stopping"
