"""The tree passes the project's type check (``[tool.mypy]`` in pyproject.toml)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

STALE_PROTOCOL = '''
from typing import Protocol


class Core(Protocol):
    def track(self, image: bytes) -> float: ...


def step(core: Core) -> float:
    return core.track(b"", estimate_scale=True)


def untyped(core):
    return core + len(3)


def incomplete(core: Core, image):
    return None
'''


def test_mypy_finds_nothing() -> None:
    # mypy's incremental cache (.mypy_cache, git-ignored) makes a repeated run take seconds
    result = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_reads_the_project_rules(tmp_path: Path) -> None:
    """The check above can fail: a call the protocol does not declare (the stale TrackerCore of issue
    13), a type error inside an unannotated function and a half-annotated function are reported."""
    bad = tmp_path / "bad.py"
    bad.write_text(STALE_PROTOCOL)
    command = [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
               "--cache-dir", str(tmp_path / "cache"), str(bad)]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 1, result.stdout + result.stderr
    for code in ("call-arg", "arg-type", "no-untyped-def"):
        assert f"[{code}]" in result.stdout, result.stdout
