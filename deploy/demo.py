"""``./run demo``: the whole system on the simulator, scenario by scenario, then the reports.

    python -m deploy.demo                          # all five scenarios of the paper
    python -m deploy.demo --scenario distractor    # one (repeat the flag for several)
    python -m deploy.demo --view --pacing realtime # and watch it: http://127.0.0.1:8080/
    python -m deploy.demo --scenario all --seed 1 --seed 2 --seed 3 --jobs 2   # every scenario, three seeds

For each scenario and seed (a *run*) this launches the ``sim`` profile (router, simulator, tracker,
re-id, motion, pose, recorder, monitor as separate processes, exactly as ``humanfollow up sim``
does), lets the simulator play the scenario to its end, and then builds the report folder from the
recording: the indicators plot (the paper's Fig. 7), the route map (Fig. 13), a contact sheet of
what the camera saw with the tracker's box and PL state, and the closed-loop metrics. A run's folder
is ``<report>/<scenario>``, or ``<report>/<scenario>-seed<N>`` when several seeds are given.

``--jobs N`` runs N of them at a time, each on its own router (lockstep only: a lockstep run's
metrics do not depend on the machine's load, a realtime run's do).

It prints one line per run as it finishes (seconds, exit code, recording size), then the disk
use of the run and the metrics table as the last lines: one column per run for up to five runs,
else one row per run with the goals that apply to every scenario. The services' logs go to
``<report>/<run>/services.log`` (the report's to ``<report>/report.log``); ``--show-logs``
shows them live instead.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import IO, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from deploy.demo_output import ScenarioOutcome, disk_use, progress_line, restarted_services, summary_lines
from services.sim.scenarios import ALL_SCENARIOS, SCENARIOS, get_scenario
from shared.settings import free_tcp_port

LOG = logging.getLogger("demo")
CHECKOUT = Path(__file__).resolve().parents[1]
RUNS_TABLE_AFTER = 5
"""More runs than this: the report prints one row per run instead of one column per run."""
LAUNCHER_STOP_S = 30.0
"""After a scenario's timeout: how long the launcher may take to stop its services before SIGKILL."""


class DemoSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    scenarios: tuple[str, ...] = Field(description="scenarios to run, in order")
    report_dir: Path = Field(description="one sub-folder per scenario is written here")
    seeds: tuple[int, ...] = Field(min_length=1, description="seeds of the simulator (people, noise): a run each")
    port: int | None = Field(description="router port; None picks a free one (per run)")
    pacing: Literal["lockstep", "realtime"] = Field(
        description="simulator clock: lockstep (reproducible metrics) or realtime")
    launcher_timeout_s: float = Field(gt=0, description="longest a scenario may take, wall clock")
    view: bool = Field(default=False, description="also start the viewer (page and Foxglove server, loopback)")
    show_logs: bool = Field(default=False, description="services' logs on the terminal, not in a file per scenario")
    duration_s: float | None = Field(default=None, gt=0,
                                     description="sim seconds of each scenario; None: the scenario's own length")
    jobs: int = Field(default=1, ge=1, description="runs at a time (lockstep only; each on its own router)")

    @model_validator(mode="after")
    def _jobs_need_lockstep(self) -> DemoSettings:
        if self.jobs > 1 and (self.pacing != "lockstep" or self.port is not None or self.view or self.show_logs):
            raise ValueError("--jobs > 1 needs lockstep pacing, a free port per run, no --view and no --show-logs")
        return self

    def runs(self) -> list[tuple[str, int, str]]:
        """(scenario, seed, folder name) of every run, scenario by scenario."""
        several = len(self.seeds) > 1
        return [(scenario, seed, f"{scenario}-seed{seed}" if several else scenario)
                for scenario in self.scenarios for seed in self.seeds]

    def log_file(self, name: str) -> Path | None:
        return None if self.show_logs else self.report_dir / name / "services.log"


def _log_target(path: Path | None) -> IO[str] | None:
    """Where a child's output goes: the file (truncated), or None for the terminal."""
    return None if path is None else path.open("w", encoding="utf-8")


def tail(path: Path | None, lines: int = 15) -> str:
    if path is None or not path.is_file():
        return ""
    return "\n".join(path.read_text(encoding="utf-8", errors="replace").splitlines()[-lines:])


def _launch(command: list[str], timeout_s: float, target: IO[str] | None) -> int | None:
    """Run the launcher; its exit code, or None when it overran ``timeout_s`` and was stopped."""
    with subprocess.Popen(command, stdout=target, stderr=subprocess.STDOUT if target is not None else None) as child:
        try:
            return child.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            child.terminate()  # the launcher stops its services (SIGTERM, then SIGKILL after its grace)
            try:
                child.wait(timeout=LAUNCHER_STOP_S)
            except subprocess.TimeoutExpired:
                child.kill()
            return None


def run_scenario(settings: DemoSettings, scenario: str, seed: int, name: str) -> tuple[ScenarioOutcome, Path]:
    """Run one scenario closed loop into folder ``name``; returns how it ended and where its recording is."""
    folder = settings.report_dir / name
    folder.mkdir(parents=True, exist_ok=True)
    recording = folder / "recording.mcap"
    gallery = folder / "gallery.npz"  # each run enrols the person anew, from its own first frames
    for stale in (recording, gallery):
        stale.unlink(missing_ok=True)
    port = settings.port or free_tcp_port()
    command = [
        sys.executable, "-m", "deploy.launcher", "up", "sim", "--port", str(port),
        "--set", f"sim.scenario={scenario}", "--set", f"sim.seed={seed}",
        "--param", f"out={recording}", "--set", f"reid.gallery={gallery}",
        "--extra", f"sim=--{settings.pacing} --contact-sheet {folder / 'camera.png'}",
    ]
    if settings.pacing == "lockstep":  # every service in the loop answers each frame (docs/sim.md, Lockstep)
        command += ["--extra", "sim=--lockstep-reid", "--extra", "tracker=--lockstep", "--extra", "reid=--lockstep",
                    "--extra", "motion=--lockstep"]
    if settings.duration_s is not None:  # a short run (the docs test): the scenario's first seconds
        command += ["--set", f"sim.duration-s={settings.duration_s}"]
    if not settings.view:
        command += ["--skip", "viewer"]
    log = settings.log_file(name)
    header = (f"scenario {scenario}, seed {seed} ({get_scenario(scenario).duration_s:.0f} s of sim time): "
              f"{' '.join(command[2:])}")
    LOG.debug("%s", header)
    started = time.monotonic()
    exit_code: int | None
    target = _log_target(log)
    try:
        if target is not None:
            target.write(header + "\n")
            target.flush()
        exit_code = _launch(command, settings.launcher_timeout_s, target)
    finally:
        if target is not None:
            target.close()
    size = recording.stat().st_size if recording.is_file() else None
    restarts = restarted_services(log.read_text(encoding="utf-8", errors="replace")) if log is not None else ()
    outcome = ScenarioOutcome(scenario=name, seconds=time.monotonic() - started, exit_code=exit_code,
                              recording_bytes=size, log=log, restarts=restarts)
    return outcome, recording


def build_reports(settings: DemoSettings, recordings: list[Path]) -> tuple[int, str]:
    """One report folder per recording; returns the exit code and the metrics table."""
    command = [sys.executable, "-m", "lab.report", *map(str, recordings),
               "--out", str(settings.report_dir if len(recordings) > 1 else recordings[0].parent),
               "--table", "runs" if len(recordings) > RUNS_TABLE_AFTER else "metrics"]
    log = None if settings.show_logs else settings.report_dir / "report.log"
    target = _log_target(log)
    try:
        completed = subprocess.run(command, check=False, stdout=subprocess.PIPE, stderr=target, text=True)
    finally:
        if target is not None:
            target.close()
    if completed.returncode != 0 and log is not None:
        LOG.error("the report failed (exit %d); the end of %s:\n%s", completed.returncode, log, tail(log))
    return completed.returncode, completed.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="./run demo", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", choices=[*sorted(ALL_SCENARIOS), "all"], dest="scenarios",
                        help="scenario to run (repeatable; default: the paper's five; all: every scenario)")
    parser.add_argument("--report", type=Path, default=Path("reports"), help="report folder")
    parser.add_argument("--seed", type=int, action="append", dest="seeds",
                        help="simulator seed (repeatable: a run per scenario and seed; default 1)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="runs at a time, each on its own router (lockstep only; default 1)")
    parser.add_argument("--port", type=int, default=None, help="router port (default: a free one)")
    parser.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep (default): every frame waits for the tracker, so the metrics "
                             "do not depend on the machine's load; realtime: sim time is wall time")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit per scenario, s")
    parser.add_argument("--view", action="store_true",
                        help="watch the run live: http://127.0.0.1:8080/ in a browser, or Foxglove on "
                             "ws://127.0.0.1:8765 (best with --pacing realtime)")
    parser.add_argument("--show-logs", action="store_true",
                        help="show the services' logs live on the terminal (default: a services.log "
                             "file in each scenario's report folder)")
    parser.add_argument("--duration-s", type=float, default=None,
                        help="play only the first S sim seconds of each scenario (a quick check)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s demo %(levelname)s: %(message)s")
    scenarios = args.scenarios or list(SCENARIOS)
    if "all" in scenarios:
        scenarios = sorted(ALL_SCENARIOS)
    try:
        settings = DemoSettings(scenarios=tuple(scenarios), report_dir=args.report, seeds=tuple(args.seeds or (1,)),
                                port=args.port, pacing=args.pacing, launcher_timeout_s=args.timeout,
                                view=args.view, show_logs=args.show_logs, duration_s=args.duration_s,
                                jobs=args.jobs)
    except ValueError as error:
        parser.error(str(error))
    return run_demo(settings)


def _failure(settings: DemoSettings, outcome: ScenarioOutcome, recording: Path) -> str | None:
    """Why a run's launch failed, or None when it ended well with a recording."""
    if outcome.exit_code == 0 and outcome.recording_bytes is not None:
        return None
    if outcome.exit_code is None:
        return f"timed out after {settings.launcher_timeout_s:.0f} s"
    if outcome.exit_code == 0:
        return f"wrote no recording ({recording})"
    return f"ended with exit code {outcome.exit_code}"


def run_demo(settings: DemoSettings) -> int:
    if settings.view:
        print("watch live: http://127.0.0.1:8080/ (browser) or ws://127.0.0.1:8765 (Foxglove)", flush=True)
    runs = settings.runs()
    finished: dict[int, tuple[ScenarioOutcome, Path]] = {}
    with ThreadPoolExecutor(settings.jobs) as pool:
        futures = {pool.submit(run_scenario, settings, *run): i for i, run in enumerate(runs)}
        for done, future in enumerate(as_completed(futures), start=1):
            outcome, recording = future.result()
            print(progress_line(outcome, done, len(runs)), flush=True)
            problem = _failure(settings, outcome, recording)
            if problem is not None:
                LOG.error("run %s %s%s", outcome.scenario, problem,
                          f"; the end of {outcome.log}:\n{tail(outcome.log)}" if outcome.log else "")
                pool.shutdown(wait=True, cancel_futures=True)  # the runs under way end; no new one starts
                return 1
            finished[futures[future]] = outcome, recording
    outcomes = [finished[i][0] for i in sorted(finished)]
    recordings = [finished[i][1] for i in sorted(finished)]
    status, table = build_reports(settings, recordings)
    written = disk_use([settings.report_dir / o.scenario for o in outcomes] + [settings.report_dir / "report.log"])
    cleanable = settings.report_dir.resolve() == (CHECKOUT / "reports").resolve()
    print("\n".join(summary_lines(outcomes, written, settings.report_dir, table, cleanable=cleanable)), flush=True)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
