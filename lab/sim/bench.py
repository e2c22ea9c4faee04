"""Render-speed benchmark: frames per second of the simulator at 640x480 on one core.

    python -m lab.sim.bench [--scenario distractor] [--frames 300] [--seed 1]

Measures a whole simulation step (people, robot, z-buffer render, sensor noise, ground truth,
message construction) over consecutive frames of a scenario, with OpenCV limited to one thread,
and prints the median and the 90th-percentile frame time. The first ``--warmup`` frames are not
counted. On a shared machine, run it while the machine is otherwise idle.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import cv2

from services.sim.scenarios import SCENARIOS, get_scenario
from services.sim.simulation import SimSettings, Simulation

log = logging.getLogger("sim.bench")


def measure(scenario: str, frames: int, seed: int, warmup: int) -> tuple[list[float], list[float]]:
    """(wall seconds, CPU seconds of this thread) per step for ``frames`` steps after ``warmup``."""
    sim = Simulation(get_scenario(scenario), seed, SimSettings())
    for _ in sim.run(warmup):
        pass
    wall, cpu = [], []
    steps = sim.run(frames)
    while True:
        start, start_cpu = time.perf_counter(), time.thread_time()
        if next(steps, None) is None:
            break
        wall.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
    return wall, cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.sim.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="all", choices=["all", *SCENARIOS], help="scenario to time")
    parser.add_argument("--frames", type=int, default=300, help="timed frames per scenario")
    parser.add_argument("--warmup", type=int, default=10, help="untimed frames first")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cv2.setNumThreads(1)
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    all_wall: list[float] = []
    all_cpu: list[float] = []
    log.info("%-20s %6s  %-28s %-28s", "scenario", "frames", "wall: median (fps), p90", "CPU: median (fps), p90")
    for name in names:
        wall, cpu = measure(name, args.frames, args.seed, args.warmup)
        all_wall += wall
        all_cpu += cpu
        log.info("%-20s %6d  %s   %s", name, len(wall), _summary(wall), _summary(cpu))
    log.info("%-20s %6d  %s   %s", "ALL", len(all_wall), _summary(all_wall), _summary(all_cpu))
    log.info("wall time includes waiting for a busy CPU; CPU time is this thread's own work (one core)")
    return 0


def _summary(times: list[float]) -> str:
    median = statistics.median(times)
    p90 = sorted(times)[int(0.9 * (len(times) - 1))]
    return f"{median * 1e3:5.1f} ms ({1.0 / median:5.1f} fps), {p90 * 1e3:5.1f} ms"


if __name__ == "__main__":
    raise SystemExit(main())
