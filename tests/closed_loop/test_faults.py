"""Fault injection on the running system: SIGKILL and SIGSTOP of every service and of the router
while the robot follows; the base stops, the launcher restarts what failed, following resumes.

One process graph for all faults (``deploy.launcher up sim`` with the recorder on small keys),
the simulator in real time (``--realtime``: a fault's delays are wall-clock delays, as on a
robot) on ``face_to_face``: the target faces the robot and steps from side to side, so the robot
keeps turning after her and her face is in view most of the time. Per fault, in order:

1. wait until the robot follows (a moving ``following`` command), then send the signal;
2. *time to zero*: the first moment the base's command is zero, i.e. the first ``stopped-*``
   zero command from motion the watch receives, or the simulator's deadman logging that it
   stopped the base (motion or the router gone), whichever comes first. Only for the faults
   that can affect the base (tracker, motion, router); the others follow on (a stale track now
   and then on this loaded 2-core machine, while a restarting service loads its models, stops
   the robot for a moment: counted in the log, not asserted);
3. *restart*: the launcher restarts the process (a SIGKILLed one on its exit, a SIGSTOPped one
   when the watchdog finds its Health stopped); the restart time is its new process logging
   ``running`` (the router: ``listening``);
4. *follow again*: the first ``following`` command after the restart based on a track on the
   target (``tests.closed_loop.image_boxes.track_on_target``).

The figures are logged as a table (``-o log_cli=true --log-cli-level=INFO``; the latest run in the README,
*Measured figures*; every run in docs/faults.md).
"""

from __future__ import annotations

import logging
import os
import re
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from shared.schemas import Box
from shared.settings import free_tcp_port
from tests.closed_loop.analysis import FOLLOW_REASONS, follows, stopped
from tests.closed_loop.graph import SERVICES, Graph, Streams, Watch
from tests.closed_loop.image_boxes import track_on_target
from tests.procs import ServiceProcess

pytestmark = pytest.mark.integration
log = logging.getLogger("tests.closed_loop.faults")

ZERO_WITHIN_S = 0.5
"""Issue 14: the base's commanded speed is zero this soon after the fault."""
FOLLOW_AGAIN_WITHIN_S = 5.0
"""Issue 14: from the restarted process running to the robot following the target again."""
AFFECT_THE_BASE = ("tracker", "motion", "router")
FAULTS = [(name, sig) for name in ("tracker", "motion", "reid", "pose", "recorder", "monitor", "router")
          for sig in (signal.SIGKILL, signal.SIGSTOP)]


class FaultGraph(Graph):
    """The sim profile with the recorder on (on the commands and tracks only: frames would be
    ~45 MB/s to disk) and the watchdog's default settings."""

    def start(self) -> None:
        keys = f"humanfollow/{self.robot_id}/motion/**,humanfollow/{self.robot_id}/tracker/**"
        self.launcher = ServiceProcess(
            "deploy.launcher", "up", "sim", "--port", str(self.port), "--robot-id", self.robot_id,
            "--skip", "sim", "--grace", "3", "--param", f"out={self.workdir / 'faults.mcap'}",
            "--set", f"reid.gallery={self.workdir / 'gallery.npz'}", "--extra", f"recorder=--keys {keys}")
        for name in (*SERVICES, "recorder", "monitor"):
            self.wait_running(name, after=0.0)

    def pid(self, name: str) -> int:
        return self.pid_of(name)

    def wait_restarted(self, name: str, after: float, timeout: float = 60.0) -> float:
        """Time of the first ``running`` (router: ``listening``) of a new process of ``name``."""
        assert self.launcher is not None
        if name == "router":
            return self.launcher.wait_for(r"\[router\].*listening on", timeout, after=after)
        return self.wait_running(name, after=after, timeout=timeout)


@dataclass
class Outcome:
    name: str
    sig: str
    zero_s: float | None        # fault -> base commanded zero (None: it was not stopped)
    spawn_s: float              # fault -> the launcher started a new process
    restart_s: float            # fault -> the new process running
    follow_s: float | None      # restart -> following the target again
    how: str                    # what stopped the base


OUTCOMES: list[Outcome] = []


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[FaultGraph, Watch, ServiceProcess]]:
    port = free_tcp_port()
    workdir = tmp_path_factory.mktemp("faults")
    graph = FaultGraph(port, workdir)
    sim: ServiceProcess | None = None
    watch_streams = Streams()
    try:
        graph.start()
        with Watch(graph.endpoint, graph.robot_id) as watch, graph.sim("face_to_face", "--realtime") as sim:
            try:
                yield graph, watch, sim
            finally:
                watch_streams = watch.snapshot()
    finally:
        graph.stop()
        (workdir / "launcher.log").write_text(graph.output())
        (workdir / "sim.log").write_text("" if sim is None else sim.output())
        (workdir / "streams.txt").write_text(_streams_text(watch_streams))
        log.info("logs of the run: %s", workdir)
        _log_table()


def _log_table() -> None:
    if not OUTCOMES:
        return
    rows = ["| fault | base commanded zero after | new process started after | running after "
            "| following the target again, after the restart |", "|---|---|---|---|---|"]
    for o in OUTCOMES:
        zero = "not stopped (cannot affect it)" if o.zero_s is None else f"{o.zero_s:.2f} s ({o.how})"
        follow = "-" if o.follow_s is None else f"{o.follow_s:.2f} s"
        rows.append(f"| {o.sig} {o.name} | {zero} | {o.spawn_s:.2f} s | {o.restart_s:.2f} s | {follow} |")
    log.info("fault table:\n%s", "\n".join(rows))


def _deadman_at(sim: ServiceProcess, after: float) -> float | None:
    for stamp, line in list(sim.lines):
        if stamp >= after and "deadman:" in line and "base stopped" in line:
            return stamp
    return None


def _zero_at(watch: Watch, sim: ServiceProcess, after: float, timeout: float) -> tuple[float | None, str]:
    deadline = time.monotonic() + timeout
    while True:
        by_motion = next((t for t, c in watch.snapshot().commands if t >= after and stopped(c)), None)
        by_deadman = _deadman_at(sim, after)
        found = [(t, how) for t, how in ((by_motion, "motion's zero"), (by_deadman, "the base's deadman"))
                 if t is not None]
        if found:
            return min(found)
        if time.monotonic() >= deadline:
            return None, ""
        time.sleep(0.02)


def _following_target(streams: Streams, after: float) -> float | None:
    tracks = {track.stamp_ns: track for _, track in streams.tracks}
    truths = {truth.stamp_ns: truth for _, truth in streams.truth}
    for stamp, command in streams.commands:
        if stamp < after or command.reason not in FOLLOW_REASONS:
            continue
        track, truth = tracks.get(command.stamp_ns), truths.get(command.stamp_ns)
        if track is not None and truth is not None and track_on_target(track, truth):
            return stamp
    return None


def _wait_following_target(watch: Watch, after: float, timeout: float) -> float | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = _following_target(watch.snapshot(), after)
        if found is not None:
            return found
        time.sleep(0.05)
    return None


@pytest.mark.parametrize(("name", "sig"), FAULTS, ids=[f"{s.name}-{n}" for n, s in FAULTS])
def test_fault(system: tuple[FaultGraph, Watch, ServiceProcess], name: str, sig: signal.Signals) -> None:
    graph, watch, sim = system
    assert sim.process.poll() is None, f"the simulator ended:\n{sim.output()[-3000:]}"
    moving_at = watch.wait_for_command(follows, timeout=30.0, after=time.monotonic())
    assert moving_at is not None, f"the robot does not follow before the fault:\n{graph.output()[-4000:]}"
    pid = graph.pid(name)
    fault_at = time.monotonic()
    os.kill(pid, sig)
    log.info("%s %s at host monotonic %.3f (wall %s)", sig.name, name, fault_at,
             time.strftime("%H:%M:%S", time.gmtime()))
    zero_at, how = _zero_at(watch, sim, fault_at, timeout=3.0) if name in AFFECT_THE_BASE else (None, "")
    assert graph.launcher is not None
    spawned = graph.launcher.wait_for(rf"started {name} \(pid \d+\)", 30.0, after=fault_at)
    restarted = graph.wait_restarted(name, after=fault_at)
    assert graph.pid(name) != pid, f"the launcher did not start a new {name}"
    follow_at = _wait_following_target(watch, restarted, timeout=FOLLOW_AGAIN_WITHIN_S)
    outcome = Outcome(name, sig.name, None if zero_at is None else zero_at - fault_at, spawned - fault_at,
                      restarted - fault_at,
                      None if follow_at is None else follow_at - restarted, how)
    OUTCOMES.append(outcome)
    if name not in AFFECT_THE_BASE:
        stops = [c.reason for t, c in watch.snapshot().commands if fault_at <= t <= restarted and stopped(c)]
        log.info("%s %s: %d zero commands (%s) between the fault and the restart", sig.name, name, len(stops),
                 ", ".join(sorted(set(stops))) or "none")
    log.info("%s %s: zero after %s, new process after %.2f s, running after %.2f s, following again %s s "
             "after that (%s)", sig.name, name, None if zero_at is None else round(zero_at - fault_at, 3),
             spawned - fault_at, restarted - fault_at,
             None if follow_at is None else round(follow_at - restarted, 2), how or "-")
    context = "\n".join(line for line in graph.output().splitlines()[-60:] if not re.search(r"status ", line))
    if name in AFFECT_THE_BASE:
        assert zero_at is not None and zero_at - fault_at <= ZERO_WITHIN_S, \
            f"the base was not commanded zero within {ZERO_WITHIN_S} s ({outcome}):\n{context}"
    assert follow_at is not None and follow_at - restarted <= FOLLOW_AGAIN_WITHIN_S, \
        f"not following the target within {FOLLOW_AGAIN_WITHIN_S} s of the restart ({outcome}):\n{context}"


def _streams_text(streams: Streams) -> str:
    """What the watch received, in receive order (host monotonic s), for reading a run's log."""
    lines = [(t, f"track {m.seq} frame {m.frame_seq} stamp {m.stamp_ns / 1e9:.3f} id {m.track_id} PL {m.pl} "
                 f"psr {m.psr:.1f} depth {m.depth_m:.2f} latency {m.latency_ms:.0f} ms box {_box(m.box)}")
             for t, m in streams.tracks]
    lines += [(t, f"command {m.seq} stamp {m.stamp_ns / 1e9:.3f} {m.reason} {m.linear:+.2f} {m.angular:+.2f}")
              for t, m in streams.commands]
    lines += [(t, f"truth frame {m.frame_seq} stamp {m.stamp_ns / 1e9:.3f} target {_box(m.target_box)} "
                 f"visible {m.visible_fraction:.2f}") for t, m in streams.truth]
    lines += [(t, f"reacquired frame {m.frame_seq} stamp {m.stamp_ns / 1e9:.3f}") for t, m in streams.reacquired]
    return "".join(f"{t:.3f} {text}\n" for t, text in sorted(lines, key=lambda line: line[0]))


def _box(box: Box | None) -> str:
    return "-" if box is None else f"{box.x:.0f},{box.y:.0f} {box.w:.0f}x{box.h:.0f}"
