"""The docs test: every ``<!-- run: fast ... -->`` command block of the README and docs/ is run.

The commands run in a copy of the checkout (its tracked and new files, the real ``.venv`` linked
in, ``../shared`` beside it when there is one), in document order (README first, then docs/ by
name: the README's replay names the recording its demo step wrote), with the block's fast ARGS
appended, from a shell whose PATH has no venv on it: a command that needs an activated venv, a
renamed flag or a file no earlier step writes fails here. Blocks marked ``skip`` carry their
reason instead (tests/docs/test_docs_blocks.py checks that every block has one of the two).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.docs.blocks import documents, extract

pytestmark = [pytest.mark.integration, pytest.mark.load_tolerant,
              pytest.mark.xdist_group("docs")]  # one worker, in document order
ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 300.0
"""Per command: a short demo takes about 30 s at load 8 on 2 cores; CI machines may be slower."""

COMMANDS = [(block.where, command) for path in documents(ROOT) for block in extract(path)
            if block.action == "fast" for command in block.runnable()]


@pytest.fixture(scope="module")
def checkout(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A copy of this checkout that a command may write into (reports/, recordings/, var/); removed after."""
    base = tmp_path_factory.mktemp("docs")
    copy = base / ROOT.name
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=ROOT,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        source = ROOT / name
        if source.is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, copy / name)
    (copy / ".venv").symlink_to(ROOT / ".venv")
    shared = ROOT.parent / "shared"
    if shared.exists():
        (base / "shared").symlink_to(shared.resolve())
    yield copy
    shutil.rmtree(base)  # the demo's recordings: tens of MB


def _environment(copy: Path) -> dict[str, str]:
    """The user's environment without an activated venv; the copy's code first on the path."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME") and not k.startswith("HF_")}
    path = [p for p in env.get("PATH", "/usr/bin:/bin").split(os.pathsep)
            if not (Path(p).parent / "pyvenv.cfg").exists()]
    env["PATH"] = os.pathsep.join(path)
    env["PYTHONPATH"] = str(copy)
    return env


def _demo_output(stdout: str) -> None:
    """``./run demo``: a line per scenario, the disk use, and the metrics table as the last lines."""
    lines = stdout.strip().splitlines()
    table = [i for i, line in enumerate(lines) if line.startswith("| metric |")]
    assert table, stdout
    assert all(line.startswith("|") for line in lines[table[0]:]), "the table must be the last lines"
    before = lines[:table[0]]
    assert len(before) >= 2 and all(line.startswith("[") for line in before[:-1]), before
    assert "this run wrote" in before[-1] and "recordings" in before[-1], before[-1]


def _replay_output(stdout: str) -> None:
    """``./run up replay``: the replay says how far it got and ends with its result."""
    assert "replay: " in stdout and " frames of a " in stdout, stdout[-3000:]
    assert "starts from the recording's TargetInit" in stdout, "the demo's recording holds re-id's target"


CHECKS: dict[str, Callable[[str], None]] = {"./run demo": _demo_output, "./run up replay": _replay_output}


@pytest.mark.parametrize(("where", "command"), COMMANDS, ids=[f"{w} {c[:60]}" for w, c in COMMANDS])
def test_the_command_runs_as_written(checkout: Path, where: str, command: str) -> None:
    started = time.monotonic()
    completed = subprocess.run(["bash", "-c", command], cwd=checkout, env=_environment(checkout),
                               capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    elapsed = time.monotonic() - started
    output = completed.stdout + completed.stderr
    assert completed.returncode == 0, (f"{where}: `{command}` exited {completed.returncode} after {elapsed:.0f} s; "
                                       f"the end of its output:\n{output[-4000:]}")
    for prefix, check in CHECKS.items():
        if command.startswith(prefix):
            check(completed.stdout if prefix == "./run demo" else output)
