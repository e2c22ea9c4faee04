"""The dataflow of the system, read from the services' declarations (``shared.node.Node``).

Every ``services/<name>/__main__.py`` declares ``NODE``; this module finds them, checks each
launch profile (every input a service needs has a publisher in the same profile) and prints the
services-and-keys table of the README, so the table is generated, not kept by hand:

    python -m deploy.dataflow                 # check every profile, print the table (Markdown)
    python -m deploy.dataflow --check-readme  # exit 1 if README.md's table differs
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from deploy.profiles import DEFAULT_PROFILES, Profile, load_profiles
from shared.keys import Keys
from shared.node import ANY_KEY, Node

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BEGIN, END = "<!-- dataflow:begin (python -m deploy.dataflow) -->", "<!-- dataflow:end -->"

EXTERNAL_NODES = ("router",)
"""Profile entries that are not bus nodes of services/ (none today; the router is started apart)."""


def discover(root: Path = ROOT / "services", package: str = "services") -> dict[str, Node[Any]]:
    """Every ``<package>.<folder>.__main__.NODE`` under ``root``, by node name."""
    nodes: dict[str, Node[Any]] = {}
    for folder in sorted(p for p in root.iterdir() if (p / "__main__.py").is_file()):
        module = importlib.import_module(f"{package}.{folder.name}.__main__")
        node = getattr(module, "NODE", None)
        if not isinstance(node, Node):
            raise ValueError(f"{package}.{folder.name}.__main__ declares no NODE (shared.node.Node)")
        if node.name != folder.name:
            raise ValueError(f"{folder}: NODE is named {node.name!r}; folder and node must share a name")
        node.check()
        nodes[node.name] = node
    return nodes


@dataclass(frozen=True)
class Gap:
    """An input that no service of the profile publishes."""

    profile: str
    service: str
    topic: str

    def __str__(self) -> str:
        return f"profile {self.profile}: {self.service} reads {self.topic!r} but nothing there publishes it"


def _node_of(service: str, module: str | None, nodes: Mapping[str, Node[Any]]) -> Node[Any] | None:
    return nodes.get(module.rsplit(".", 1)[-1] if module else service)


def gaps(profile_name: str, profile: Profile, nodes: Mapping[str, Node[Any]]) -> list[Gap]:
    """Inputs of the profile's services that nothing in the profile publishes."""
    members = [(name, _node_of(name, spec.module, nodes)) for name, spec in profile.services.items()]
    unknown = [name for name, node in members if node is None and name not in EXTERNAL_NODES]
    if unknown:
        raise ValueError(f"profile {profile_name}: {', '.join(unknown)} is not a service with a NODE declaration")
    running = [node for _, node in members if node is not None]
    published = {topic for node in running for topic in node.outputs}
    found = []
    for node in running:
        for need in node.inputs:
            if need.optional or need.topic in (ANY_KEY, "all_health"):
                continue
            if need.topic not in published and ANY_KEY not in published:
                found.append(Gap(profile_name, node.name, need.topic))
    return found


def _key(name: str) -> str:
    keys = Keys("robot")
    value = getattr(keys, name)
    return "/".join(value.key.split("/")[2:])


def _names(topics: Iterable[str]) -> str:
    names = ["any keys" if t == ANY_KEY else f"`{_key(t)}`" for t in topics]
    return ", ".join(names) or "—"


def table(nodes: Mapping[str, Node[Any]]) -> str:
    """The README's services-and-keys table (Markdown), from the declarations."""
    lines = ["| service | reads | publishes | serves | what it is |", "|---|---|---|---|---|"]
    for name, node in sorted(nodes.items()):
        reads = [f"{_names([i.topic])}{' (optional)' if i.optional else ''}"
                 + ("" if i.topic == ANY_KEY else f" *{i.delivery}*") for i in node.inputs]
        if node.reads_liveliness:
            reads.append("`*/alive` (liveliness)")
        lines.append(f"| `{name}` | {', '.join(reads) or '—'} | {_names(node.outputs)} | {_names(node.serves)} | "
                     f"{node.summary} |")
    return "\n".join(lines)


def readme_table(text: str) -> str | None:
    if BEGIN not in text or END not in text:
        return None
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dataflow", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--profiles", type=Path, default=DEFAULT_PROFILES, help="launcher profiles file")
    parser.add_argument("--check-readme", action="store_true", help="compare with README.md's table")
    parser.add_argument("--write-readme", action="store_true", help="replace README.md's table with this one")
    args = parser.parse_args(argv)
    nodes = discover()
    profiles = load_profiles(args.profiles)
    problems = [gap for name, profile in profiles.profiles.items() for gap in gaps(name, profile, nodes)]
    for problem in problems:
        print(problem, file=sys.stderr)
    generated = table(nodes)
    text = README.read_text()
    if args.write_readme:
        before, rest = text.split(BEGIN, 1)
        README.write_text(f"{before}{BEGIN}\n{generated}\n{END}{rest.split(END, 1)[1]}")
    elif args.check_readme:
        if readme_table(text) != generated:
            print("README.md's services table differs from the declarations: run "
                  "python -m deploy.dataflow --write-readme", file=sys.stderr)
            return 1
    else:
        print(generated)
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
