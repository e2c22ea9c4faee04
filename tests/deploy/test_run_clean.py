"""``./run clean`` on a throw-away copy of the checkout: what the runs wrote goes, nothing else."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

RUN = Path(__file__).resolve().parents[2] / "run"


def _write(path: Path, text: str = "x") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture
def checkout(tmp_path: Path) -> Path:
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    shutil.copy(RUN, tmp_path / "run")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    _write(tmp_path / "var" / "README.md", "tracked")
    _write(tmp_path / "lab" / "tool.py", "tracked")
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "tracked files"], check=True)
    return tmp_path


def _clean(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["bash", str(root / "run"), "clean"], capture_output=True, text=True, timeout=60)


def test_clean_removes_what_runs_wrote_and_keeps_venv_and_tracked_files(checkout: Path) -> None:
    _write(checkout / "reports" / "distractor" / "recording.mcap", "r" * 5000)
    _write(checkout / "recordings" / "sim.mcap")
    _write(checkout / "var" / "reid" / "gallery.npz")
    venv = _write(checkout / ".venv" / "bin" / "python")
    done = _clean(checkout)
    assert done.returncode == 0, done.stderr
    assert not (checkout / "reports").exists() and not (checkout / "recordings").exists()
    assert not (checkout / "var" / "reid").exists()
    assert (checkout / "var" / "README.md").read_text() == "tracked"
    assert (checkout / "lab" / "tool.py").is_file() and venv.is_file()
    out = done.stdout
    assert "removed reports/" in out and "removed recordings/" in out and "var/reid/" in out
    assert "README.md" not in out


def test_clean_with_nothing_to_remove_says_so_and_makes_no_venv(checkout: Path) -> None:
    shutil.rmtree(checkout / "var")
    done = _clean(checkout)
    assert done.returncode == 0, done.stderr
    assert "nothing to remove" in done.stdout
    assert not (checkout / ".venv").exists()


def test_clean_takes_no_arguments(checkout: Path) -> None:
    done = subprocess.run(["bash", str(checkout / "run"), "clean", "/"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "no arguments" in done.stderr
