"""The wheel without extras, in a fresh venv: every module imports, every entry point starts.

This is what a user (or the Docker image) gets from ``pip install humanfollow``: only the
``dependencies`` of pyproject.toml, none of the dev extra. A module importing a package that only
arrives with an extra (scipy came only with scikit-image once, and the tracker crashed at start
in every container) fails here. The venv is made without the system's site-packages and the
checks run outside the repository, so nothing is imported from the source tree.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.load_tolerant]

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("shared", "services", "deploy")

IMPORT_ALL = """
import importlib, pkgutil, sys
failed = []
count = 0
for package in sys.argv[1:]:
    root = importlib.import_module(package)
    assert "site-packages" in root.__file__, root.__file__
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        count += 1
        try:
            importlib.import_module(info.name)
        except Exception as error:
            failed.append(f"{info.name}: {type(error).__name__}: {error}")
print(count, "modules")
print("\\n".join(failed))
sys.exit(1 if failed else 0)
"""


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(work), str(ROOT)],
                   check=True, timeout=600)
    (wheel,) = work.glob("humanfollow-*.whl")
    subprocess.run([sys.executable, "-m", "venv", str(work / "venv")], check=True, timeout=120)
    python = work / "venv" / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--constraint", str(ROOT / "constraints.txt"),
                    str(wheel)], check=True, timeout=1200)
    return work / "venv"


def _env() -> dict[str, str]:
    return {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "PYTHONHOME")}


def test_every_module_of_the_wheel_imports_without_extras(venv: Path) -> None:
    installed = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "list", "--format=freeze"],
                               capture_output=True, text=True, check=True).stdout
    for extra_only in ("pytest", "scikit-image", "hypothesis", "pyrealsense2"):
        assert f"{extra_only}==" not in installed, f"{extra_only} is installed: this is not a wheel without extras"
    done = subprocess.run([str(venv / "bin" / "python"), "-c", IMPORT_ALL, *PACKAGES], cwd=venv, env=_env(),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"modules that do not import from the wheel alone:\n{done.stdout}{done.stderr}"
    assert int(done.stdout.split()[0]) > 50, done.stdout


def test_every_entry_point_starts_with_help(venv: Path) -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    started = {name: subprocess.Popen([str(venv / "bin" / name), "--help"], cwd=venv, env=_env(), text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT) for name in scripts}
    problems = []
    for name, process in started.items():
        output, _ = process.communicate(timeout=300)
        if process.returncode != 0 or "usage" not in output.lower():
            problems.append(f"{name} --help: exit code {process.returncode}\n{output[-1500:]}")
    assert not problems, "\n".join(problems)
