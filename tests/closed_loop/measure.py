"""Measure what the closed-loop tests judge, per scenario, and print a markdown table.

    python -m tests.closed_loop.measure                                # the three scenarios, lockstep
    python -m tests.closed_loop.measure --scenario distractor --open-loop   # robot on the sim's follower
    python -m tests.closed_loop.measure --pacing realtime
    python -m tests.closed_loop.measure --scenario lookalike_crossing --seed 1 --seed 2 --seed 3

Each scenario runs on the same process graph as the tests (tests/closed_loop/graph.py). With
``--open-loop`` the simulator drives the robot with its ground-truth follower (on the scenario's
leash) and ignores the commands: the disappearances then happen as scripted, and the commands
still show how tracker, re-id and motion react to them.
"""

from __future__ import annotations

import argparse
import logging
import pickle
import subprocess
import tempfile
from pathlib import Path

from lab.report.metrics import MetricSettings, Received, compute_metrics
from services.sim.scenarios import get_scenario
from shared.settings import free_tcp_port
from tests.closed_loop.analysis import (
    following_non_target,
    frames_in_view,
    judge_absences,
    judge_run,
    reacquired_after_face,
)
from tests.closed_loop.graph import running_graph

log = logging.getLogger("tests.closed_loop.measure")


def _fmt(value: float | None, scale: float = 1.0, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}"


def measure(scenario: str, pacing: str, open_loop: bool, workdir: Path, keep: Path | None = None,
            sets: tuple[str, ...] = (), seed: int = 1) -> str:
    """One table row for ``scenario``; with ``keep``, the streams (pickle) and logs are kept there."""
    args = [f"--{pacing}", "--seed", str(seed)] + (["--lockstep-timeout-s", "0.5"] if pacing == "lockstep" else [])
    args += ["--open-loop"] if open_loop else []
    with running_graph(free_tcp_port(), workdir, sets) as (graph, watch):
        with graph.sim(scenario, *args) as sim:
            sim.process.wait(60.0 + 25.0 * get_scenario(scenario).duration_s)   # a loaded machine: slow
        streams = watch.snapshot()
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        (keep / "streams.pkl").write_bytes(pickle.dumps(streams))
        (keep / "launcher.log").write_text(graph.output())
        (keep / "sim.log").write_text(sim.output())

    def received(items: list) -> list:
        return [Received(round(t * 1e9), m) for t, m in items]

    receipts = [(g.stamp_ns, round(t * 1e9)) for t, g in streams.truth]
    metrics = compute_metrics(received(streams.truth), received(streams.tracks), received(streams.commands),
                              receipts, MetricSettings(), received(streams.contacts))
    verdict = judge_run(streams)
    verdicts = judge_absences(streams)
    others = [p.person_id for p in get_scenario(scenario).people if not p.is_target]
    seen = ", ".join(f"{who} {frames_in_view(streams, who)}" for who in others) or "-"
    stops = " / ".join(_fmt(v.stop_after_vanish_s) for v in verdicts) or "none"
    follows = " / ".join(_fmt(v.follow_after_return_s) if v.absence.face_back_s is not None else "no face"
                         for v in verdicts) or "none"
    reacquired = " / ".join(_fmt(reacquired_after_face(streams, v.absence)) for v in verdicts
                            if v.absence.face_back_s is not None) or "none"
    success = "n/a" if verdict.followbench_success is None else ("yes" if verdict.followbench_success else "NO")
    return (f"| {scenario}{' (open loop)' if open_loop else ''} | {seed} | {len(verdicts)} | "
            f"{stops} | {reacquired} | {follows} | "
            f"{_fmt(metrics.distance_error_median_m)} / {_fmt(metrics.distance_error_p95_m)} | "
            f"{_fmt(metrics.distance_error_reachable_median_m)} | "
            f"{_fmt(metrics.latency_median_ms, digits=0)} / {_fmt(metrics.latency_p99_ms, digits=0)} | "
            f"{_fmt(following_non_target(streams).seconds)} | {seen} | "
            f"{verdict.collisions} / {_fmt(verdict.contact_s)} | {_fmt(verdict.min_clearance_m)} | "
            f"{_fmt(verdict.longest_standing_in_view_s)} | {_fmt(verdict.longest_out_of_view_s, digits=1)} | "
            f"{success} | {_fmt(verdict.personal_zone_s, digits=1)} |")


HEADER = ("| scenario | seed | disappearances | stop after vanishing, s | Reacquired after the face is back, s | "
          "following again after the face is back, s | "
          "distance error median / p95 (PL = 0), m | median while she is no faster than the base, m | "
          "frame-to-command latency median / p99, ms | "
          "following a non-target, s | frames with the others in view | collisions / contact, s | "
          "closest to an obstacle or bystander, m | longest standing while she is in view, s | "
          "longest out of view, s | FollowBench success | in her personal zone, s |"
          "\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.closed_loop.measure", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", dest="scenarios",
                        help="scenario (repeatable; default the three of the tests)")
    parser.add_argument("--pacing", choices=["lockstep", "realtime"], default="lockstep")
    parser.add_argument("--open-loop", action="store_true", help="robot driven by the sim's truth follower")
    parser.add_argument("--set", action="append", default=[], dest="sets", metavar="SERVICE.FLAG=VALUE",
                        help="launcher override, e.g. motion.max-linear=0.5")
    parser.add_argument("--seed", type=int, action="append", dest="seeds", help="simulator seed (repeatable; "
                                                                                 "default 1)")
    parser.add_argument("--keep", type=Path, help="keep each run's streams.pkl and logs in KEEP/<scenario>-<seed>/")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    rows = []
    for scenario in args.scenarios or ["short_disappearance", "long_disappearance", "distractor"]:
        for seed in args.seeds or [1]:
            with tempfile.TemporaryDirectory(prefix="closed_loop_") as workdir:
                keep = None if args.keep is None else args.keep / f"{scenario}-{seed}"
                try:
                    rows.append(measure(scenario, args.pacing, args.open_loop, Path(workdir), keep,
                                        tuple(args.sets), seed))
                except (TimeoutError, subprocess.TimeoutExpired) as error:   # a starved machine: say so, go on
                    rows.append(f"| {scenario} | {seed} | did not finish: {error} |")
            log.info("%s", rows[-1])
    print(HEADER)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
