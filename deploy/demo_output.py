"""What ``./run demo`` prints: one line per finished scenario, then the disk use, then the table.

Pure formatting (no processes, no bus), so the shape of the demo's output is tested without running
the simulator. The services' own logs go to a file per scenario (``services.log``), not here.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field


class ScenarioOutcome(BaseModel):
    """How one scenario's launch ended."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scenario: str = Field(description="the run's name: its scenario, and its seed when there are several")
    seconds: float = Field(ge=0, description="wall-clock time of the launch")
    exit_code: int | None = Field(description="the launcher's exit code; None when it timed out")
    recording_bytes: int | None = Field(description="size of the recording; None when none was written")
    log: Path | None = Field(description="the services' log file; None when the logs were shown live")
    restarts: tuple[str, ...] = Field(default=(), description="services the launcher restarted (crash or hang)")


RESTART_MARK = re.compile(r"\[launcher\] WARNING (\S+) .* restarting in ")


def restarted_services(log_text: str) -> tuple[str, ...]:
    """Who the launcher restarted, in order, from its log lines (``deploy.supervisor``)."""
    return tuple(match.group(1) for match in RESTART_MARK.finditer(log_text))


def human_bytes(size: int) -> str:
    """1234567 -> '1.2 MB' (decimal units, like the sizes a file manager shows)."""
    value = float(size)
    for unit in ("B", "kB", "MB", "GB"):
        if value < 1000 or unit == "GB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1000
    raise AssertionError("unreachable")


def progress_line(outcome: ScenarioOutcome, index: int, total: int) -> str:
    """``[2/5] distractor  71.3 s  exit 0  recording 1.2 GB  log reports/distractor/services.log``"""
    status = "timed out" if outcome.exit_code is None else f"exit {outcome.exit_code}"
    recording = "no recording" if outcome.recording_bytes is None \
        else f"recording {human_bytes(outcome.recording_bytes)}"
    line = f"[{index}/{total}] {outcome.scenario}  {outcome.seconds:.1f} s  {status}  {recording}"
    if outcome.restarts:  # the figures then come from a run that was interrupted: say so
        line += f"  RESTARTED {', '.join(outcome.restarts)}"
    return line if outcome.log is None else f"{line}  log {outcome.log}"


def disk_use(paths: Iterable[Path]) -> int:
    """Bytes of every file under ``paths`` (files or folders; missing ones count 0)."""
    total = 0
    for path in paths:
        if path.is_file():
            total += path.stat().st_size
        elif path.is_dir():
            total += sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())
    return total


def summary_lines(outcomes: Sequence[ScenarioOutcome], written_bytes: int, report_dir: Path,
                  table: str, *, cleanable: bool = True) -> list[str]:
    """The end of the demo: the disk use of this run, then the metrics table as the last lines.
    ``cleanable``: ``./run clean`` removes ``report_dir`` (it is the checkout's reports/)."""
    recordings = sum(o.recording_bytes or 0 for o in outcomes)
    seconds = sum(o.seconds for o in outcomes)
    lines = [f"{len(outcomes)} scenario(s) in {seconds:.0f} s; this run wrote {human_bytes(written_bytes)} "
             f"in {report_dir}/ (recordings {human_bytes(recordings)})"
             + ("; ./run clean removes it" if cleanable else "")]
    return lines + table.rstrip("\n").splitlines()
