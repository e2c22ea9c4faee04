"""``./run demo``: the whole system on the simulator, scenario by scenario, then the reports.

    python -m deploy.demo                          # all five scenarios of the paper
    python -m deploy.demo --scenario distractor    # one (repeat the flag for several)
    python -m deploy.demo --view --pacing realtime # and watch it: http://127.0.0.1:8080/

For each scenario this launches the ``sim`` profile (router, simulator, tracker, re-id, motion,
pose, recorder, monitor as separate processes, exactly as ``humanfollow up sim`` does), lets the
simulator play the scenario to its end in real time, and then builds the report folder from the
recording: the indicators plot (the paper's Fig. 7), the route map (Fig. 13), a contact sheet of
what the camera saw with the tracker's box and PL state, and the closed-loop metrics. The
metrics table of all scenarios is printed at the end.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from services.sim.scenarios import SCENARIOS, get_scenario
from shared.settings import free_tcp_port

LOG = logging.getLogger("demo")


class DemoSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    scenarios: tuple[str, ...] = Field(description="scenarios to run, in order")
    report_dir: Path = Field(description="one sub-folder per scenario is written here")
    seed: int = Field(description="seed of the simulator (people, noise)")
    port: int | None = Field(description="router port; None picks a free one")
    pacing: Literal["lockstep", "realtime"] = Field(
        description="simulator clock: lockstep (reproducible metrics) or realtime")
    launcher_timeout_s: float = Field(gt=0, description="longest a scenario may take, wall clock")
    view: bool = Field(default=False, description="also start the viewer (page and Foxglove server, loopback)")



def run_scenario(settings: DemoSettings, scenario: str) -> Path:
    """Run one scenario closed loop; returns its recording."""
    folder = settings.report_dir / scenario
    folder.mkdir(parents=True, exist_ok=True)
    recording = folder / "recording.mcap"
    gallery = folder / "gallery.npz"  # each run enrols the person anew, from its own first frames
    for stale in (recording, gallery):
        stale.unlink(missing_ok=True)
    port = settings.port or free_tcp_port()
    command = [
        sys.executable, "-m", "deploy.launcher", "up", "sim", "--port", str(port),
        "--set", f"sim.scenario={scenario}", "--set", f"sim.seed={settings.seed}",
        "--param", f"out={recording}", "--set", f"reid.gallery={gallery}",
        "--extra", f"sim=--{settings.pacing} --contact-sheet {folder / 'camera.png'}",
    ]
    if not settings.view:
        command += ["--skip", "viewer"]
    LOG.info("scenario %s (%.0f s of sim time): %s", scenario, get_scenario(scenario).duration_s,
             " ".join(command[2:]))
    completed = subprocess.run(command, timeout=settings.launcher_timeout_s, check=False)
    if completed.returncode != 0:
        raise RuntimeError(f"the sim profile ended with exit code {completed.returncode} in {scenario}")
    if not recording.exists():
        raise RuntimeError(f"no recording was written for {scenario} ({recording})")
    return recording


def build_reports(settings: DemoSettings, recordings: list[Path]) -> int:
    """One report folder per recording and the metrics table on stdout."""
    command = [sys.executable, "-m", "lab.report", *map(str, recordings),
               "--out", str(settings.report_dir if len(recordings) > 1 else recordings[0].parent)]
    return subprocess.run(command, check=False).returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="./run demo", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", choices=sorted(SCENARIOS), dest="scenarios",
                        help="scenario to run (repeatable; default: all five)")
    parser.add_argument("--report", type=Path, default=Path("reports"), help="report folder")
    parser.add_argument("--seed", type=int, default=1, help="simulator seed (default 1)")
    parser.add_argument("--port", type=int, default=None, help="router port (default: a free one)")
    parser.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep (default): every frame waits for the tracker, so the metrics "
                             "do not depend on the machine's load; realtime: sim time is wall time")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit per scenario, s")
    parser.add_argument("--view", action="store_true",
                        help="watch the run live: http://127.0.0.1:8080/ in a browser, or Foxglove on "
                             "ws://127.0.0.1:8765 (best with --pacing realtime)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s demo %(levelname)s: %(message)s")
    settings = DemoSettings(scenarios=tuple(args.scenarios or SCENARIOS), report_dir=args.report,
                            seed=args.seed, port=args.port, pacing=args.pacing,
                            launcher_timeout_s=args.timeout, view=args.view)
    recordings = []
    if settings.view:
        LOG.info("watch live: http://127.0.0.1:8080/ (browser) or ws://127.0.0.1:8765 (Foxglove)")
    for scenario in settings.scenarios:
        try:
            recordings.append(run_scenario(settings, scenario))
        except (RuntimeError, subprocess.TimeoutExpired) as error:
            LOG.error("%s", error)
            return 1
    status = build_reports(settings, recordings)
    LOG.info("reports in %s/", settings.report_dir)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
