"""Re-id's CPU in the real closed loop, per second, split by the tracker's PL.

    python -m lab.reid.loopcpu --scenario group_stop [--scenario back_turned_return] [--seed 1] [--out DIR]
                               [--env HF_REID_IDENTITY_RATE_HZ=0.5 ...] [--profile]

Runs ``deploy.demo`` in realtime pacing (the whole ``sim`` profile, one process per service, over
a real router), reads the re-id process's ``utime + stime`` from ``/proc/<pid>/stat`` once a
second, and afterwards classes each one-second window by the tracks the recorder received in it:
PL 0 when every track in it says PL 0 (the windows before re-id's enrolment ended have no track
and are left out). Prints each window's CPU (% of one core) and camera rate (frames the recorder
received: a loaded simulator renders fewer, and re-id then reads fewer), the median and p90 of
the PL 0 windows, and the load average before and after. ``--env`` passes settings to the services
(``HF_*`` variables reach every service through the launcher). ``--profile`` also records the
re-id process with py-spy, if ``PYSPY`` names its executable (measurement only, never a
dependency), into ``<out>/<run>/<scenario>/reid.speedscope.json``, from a few seconds after the enrolment.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from lab.report.loading import load_streams

PROFILE_AFTER_ENROLMENT_S = 4.0
"""py-spy starts this long after re-id logged the enrolment (the tracker's initialisation is over)."""


@dataclass(frozen=True)
class Sample:
    wall_ns: int
    pid: int
    cpu_ticks: int


def _children(pid: int) -> list[int]:
    try:
        tasks = Path(f"/proc/{pid}/task").iterdir()
        return [int(c) for t in tasks for c in (t / "children").read_text().split()]
    except OSError:
        return []


def find_service(root: int, module: str) -> int | None:
    """The descendant of ``root`` running ``python -m <module>`` (not the launcher's other children)."""
    todo = _children(root)
    while todo:
        pid = todo.pop()
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"-m" in argv and argv[argv.index(b"-m") + 1:argv.index(b"-m") + 2] == [module.encode()]:
            return pid
        todo += _children(pid)
    return None


def cpu_ticks(pid: int) -> int | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return int(fields[11]) + int(fields[12])   # utime, stime (fields 14 and 15 of stat)


def _enrolled_since(log: Path) -> bool:
    try:
        return "enrolled person" in log.read_text(errors="replace")
    except OSError:
        return False


def sample(root: subprocess.Popen, samples: list[Sample], profile: Path | None) -> None:
    spy: subprocess.Popen | None = None
    enrolled_at: float | None = None
    while root.poll() is None:
        pid = find_service(root.pid, "services.reid")
        ticks = None if pid is None else cpu_ticks(pid)
        if pid is not None and ticks is not None:
            samples.append(Sample(time.time_ns(), pid, ticks))
            if profile is not None and enrolled_at is None and _enrolled_since(profile.parent / "services.log"):
                enrolled_at = time.monotonic()
            if (profile is not None and spy is None and os.environ.get("PYSPY") and enrolled_at is not None
                    and time.monotonic() - enrolled_at > PROFILE_AFTER_ENROLMENT_S):
                spy = subprocess.Popen([os.environ["PYSPY"], "record", "--pid", str(pid), "--rate", "200",
                                        "--nonblocking", "--format", "speedscope", "-o", str(profile)],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(1.0)
    if spy is not None:
        spy.wait(timeout=30)


@dataclass(frozen=True)
class Window:
    start_s: float       # since the first sample
    pls: frozenset[int]  # PLs of the tracks the recorder received in the window
    cpu: float           # re-id's CPU, % of one core
    fps: float           # camera frames the recorder received per second (a loaded simulator renders fewer)


def windows(samples: list[Sample], recording: Path) -> list[Window]:
    streams = load_streams(recording)
    tracks, frames = streams.tracks, [log_ns for _, log_ns in streams.frame_receipts]
    hz = os.sysconf("SC_CLK_TCK")
    out = []
    for a, b in zip(samples, samples[1:], strict=False):
        if a.pid != b.pid:
            continue   # a restarted re-id
        pls = frozenset(t.msg.pl for t in tracks if a.wall_ns <= t.log_ns < b.wall_ns)
        seconds = (b.wall_ns - a.wall_ns) / 1e9
        cpu = 100.0 * (b.cpu_ticks - a.cpu_ticks) / hz / seconds
        fps = sum(a.wall_ns <= f < b.wall_ns for f in frames) / seconds
        out.append(Window((a.wall_ns - samples[0].wall_ns) / 1e9, pls, cpu, fps))
    return out


def p90(values: list[float]) -> float:
    return sorted(values)[min(len(values) - 1, round(0.9 * (len(values) - 1)))]


def print_pl0(at_pl0: list[float], extra: str = "") -> None:
    """The summary line of the PL 0 windows' CPU shares (%)."""
    print(f"  PL 0: {len(at_pl0)} windows, median {statistics.median(at_pl0):.1f} %, p90 {p90(at_pl0):.1f} %, "
          f"below 5 %: {sum(c < 5 for c in at_pl0)}{extra}")


def run(scenario: str, seed: int, out: Path, env: dict[str, str], profile: bool) -> list[float]:
    report = out / f"{scenario}-seed{seed}"
    load = os.getloadavg()
    demo = subprocess.Popen([sys.executable, "-m", "deploy.demo", "--scenario", scenario, "--seed", str(seed),
                             "--pacing", "realtime", "--report", str(report)],
                            env={**os.environ, **env}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples: list[Sample] = []
    thread = threading.Thread(target=sample, args=(demo, samples, report / scenario / "reid.speedscope.json" if profile
                                                   else None))
    thread.start()
    demo.wait()
    thread.join()
    recording = next(report.rglob("*.mcap"))
    rows = windows(samples, recording)
    at_pl0 = [w.cpu for w in rows if w.pls == {0}]
    fps = [w.fps for w in rows if w.pls == {0}]
    print(f"{scenario} seed {seed}: load before {load[0]:.2f} {load[1]:.2f}, after "
          f"{os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f}")
    print("  per window (s, PLs, CPU %, fps):", " ".join(
        f"{w.start_s:.0f}:{''.join(map(str, sorted(w.pls))) or '-'}:{w.cpu:.1f}:{w.fps:.0f}" for w in rows))
    if at_pl0:
        print_pl0(at_pl0, f"; camera {statistics.median(fps):.0f} fps (median)")
    return at_pl0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", required=True)
    parser.add_argument("--seed", action="append", type=int)
    parser.add_argument("--out", type=Path, default=Path("/tmp/loopcpu"))
    parser.add_argument("--env", action="append", default=[], help="KEY=VALUE for the services")
    parser.add_argument("--profile", action="store_true", help="record re-id with py-spy ($PYSPY)")
    args = parser.parse_args()
    env = dict(item.split("=", 1) for item in args.env)
    every: list[float] = []
    for scenario in args.scenario:
        for seed in args.seed or [1]:
            every += run(scenario, seed, args.out, env, args.profile)
    if every:
        print(f"all PL 0 windows: {len(every)}, median {statistics.median(every):.1f} %, p90 {p90(every):.1f} %, "
              f"below 5 %: {sum(c < 5 for c in every)}")


if __name__ == "__main__":
    main()
