"""No absolute path of any one machine in the repository: commands and defaults use ../shared."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MACHINE_PATH = re.compile(r"(?<![\w.])/(work|root|home/[a-z_][a-z0-9_-]*)/")
BINARY = (".png", ".jpg", ".npy", ".npz", ".mcap")


def test_no_tracked_file_names_a_machine_path() -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    offenders = []
    for name in files:
        if name.endswith(BINARY):
            continue
        try:
            text = (ROOT / name).read_text()
        except (UnicodeDecodeError, FileNotFoundError):
            continue
        offenders += [f"{name}:{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1)
                      if MACHINE_PATH.search(line)]
    assert offenders == [], "\n".join(offenders)
