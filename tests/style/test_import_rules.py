"""The floor plan, enforced: who may import whom.

- ``shared/`` is the bottom: it imports no service, no deployment code and no lab tool.
- ``services/<name>/`` imports ``shared`` and its own package; another service's module only
  where listed in ``ALLOWED_CROSS_SERVICE`` (with the reason).
- ``lab/`` (benchmarks, experiments, the report) may import anything; nothing imports ``lab``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

ALLOWED_CROSS_SERVICE: dict[tuple[str, str], str] = {
    ("sim", "services.motion.controller"):
        "the simulator's follower mode drives the robot with the pure motion controller",
    ("pose", "services.sim.world"):
        "the route map is drawn over the simulator's map format (maps/*.yaml)",
}
"""(importing service, imported module) -> why the pair is allowed."""


def _imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append(node.module)
    return found


def _modules(folder: str) -> list[Path]:
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)


def _top(module: str) -> str:
    return module.split(".")[0]


def test_the_import_rules_see_every_package() -> None:
    assert _modules("services") and _modules("shared") and _modules("lab") and _modules("deploy")


def test_nothing_outside_lab_imports_lab() -> None:
    offenders = [f"{p.relative_to(ROOT)}: {m}" for folder in ("services", "shared", "deploy")
                 for p in _modules(folder) for m in _imports(p) if _top(m) == "lab"]
    assert offenders == []


def test_shared_imports_only_itself_and_third_party_code() -> None:
    offenders = [f"{p.relative_to(ROOT)}: {m}" for p in _modules("shared") for m in _imports(p)
                 if _top(m) in ("services", "deploy", "lab", "tests")]
    assert offenders == []


def test_a_service_imports_only_shared_and_itself_except_the_listed_pairs() -> None:
    offenders, used = [], set()
    for path in _modules("services"):
        parts = path.relative_to(ROOT / "services").parts
        if len(parts) < 2:
            continue  # services/__init__.py
        service = parts[0]
        for module in _imports(path):
            pieces = module.split(".")
            if pieces[0] in ("deploy", "tests"):
                offenders.append(f"{path.relative_to(ROOT)}: {module}")
            if pieces[0] != "services" or len(pieces) < 2 or pieces[1] == service:
                continue
            if (service, module) in ALLOWED_CROSS_SERVICE:
                used.add((service, module))
            else:
                offenders.append(f"{path.relative_to(ROOT)}: {module}")
    assert offenders == []
    assert used == set(ALLOWED_CROSS_SERVICE), "an allowed pair no longer occurs: drop it from the list"
