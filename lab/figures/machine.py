"""Where and when figures were measured: date, commit, CPU model, cores, load average."""

from __future__ import annotations

import datetime
import os
import subprocess
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field


class Machine(BaseModel):
    """The facts a figure depends on, beside the code."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    date: str = Field(description="UTC, minutes")
    commit: str = Field(description="short commit hash, '+changes' when the tree differs from it")
    cpu: str = Field(description="CPU model name")
    cores: int = Field(ge=1, description="logical cores")
    load: tuple[float, float, float] = Field(description="load average over 1, 5, 15 min")


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def commit(root: Path) -> str:
    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=False)
        return done.stdout.strip() if done.returncode == 0 else ""

    head = git("rev-parse", "--short", "HEAD") or "no commit"
    return head + ("+changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def now(root: Path) -> Machine:
    return Machine(date=datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"), commit=commit(root),
                   cpu=cpu_model(), cores=os.cpu_count() or 1, load=os.getloadavg())


def describe(before: Machine, after: Machine) -> str:
    """``2026-12-21 14:02 UTC, commit abc1234, Intel Xeon ... (2 cores), load 0.4 -> 1.9``"""
    return (f"{before.date}, commit {before.commit}, {before.cpu} ({before.cores} cores), "
            f"load average {before.load[0]:.1f} before, {after.load[0]:.1f} after")
