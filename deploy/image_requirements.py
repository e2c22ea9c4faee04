"""Print the requirements of pyproject.toml (plus chosen extras), one per line.

The Docker image installs these first, pinned by constraints.txt, in a layer of its own: it only
changes when pyproject.toml or constraints.txt does, not with every edit of the code.

    python deploy/image_requirements.py pyproject.toml realsense > requirements.txt
"""

from __future__ import annotations

import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path


def requirements(pyproject: Path, extras: Sequence[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]
    optional = project["optional-dependencies"] if "optional-dependencies" in project else {}
    unknown = [extra for extra in extras if extra not in optional]
    if unknown:
        raise SystemExit(f"unknown extras {', '.join(unknown)}; pyproject.toml has: {', '.join(optional)}")
    found = list(project["dependencies"])
    for extra in extras:
        found += optional[extra]
    return found


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        raise SystemExit("usage: image_requirements.py PYPROJECT [EXTRA[,EXTRA]...]")
    extras = [name.strip() for arg in args[1:] for name in arg.split(",") if name.strip()]
    print("\n".join(requirements(Path(args[0]), extras)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
