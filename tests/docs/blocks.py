"""The command blocks of the README and docs/*.md, and how the docs test treats each one.

A fenced block tagged ``bash``, ``sh``, ``shell`` or ``console`` is a command block. The line just
before it (blank lines allowed between) is an HTML comment, invisible on the rendered page, that
says what the docs test does with it:

    <!-- run: fast -->                  every command as written
    <!-- run: fast ARGS -->             every command with ARGS appended (short durations, few frames)
    <!-- run: skip REASON -->           not run, for REASON (hardware, a long run, docker, ...)

A command is one line (``\\`` continues it), its ``# comment`` stripped. A project command uses
``./run ...`` or the venv's entry points (``.venv/bin/...``), never a bare ``python`` or
``humanfollow`` that only an activated venv would find. Untagged blocks are output and may not
hold commands, except as a transcript after ``$ `` (held to the same rule).
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

COMMAND_LANGUAGES = frozenset({"bash", "sh", "shell", "console"})
FENCE = re.compile(r"^(\s*)```(\S*)\s*$")
MARKER = re.compile(r"^\s*<!--\s*run:\s*(fast|skip)\b\s*(.*?)\s*-->\s*$")
VENV_ONLY = ("python", "python3", "pip", "pip3", "pytest", "humanfollow")
"""Programs that only an activated venv finds: a project command names them through .venv/bin/."""
SHELL_OPERATORS = frozenset({"&&", "||", "|", ";", ">", ">>", "<", "&"})
INLINE_CODE = re.compile(r"`([^`\n]+)`")


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # 1-based line of the opening fence
    language: str
    body: tuple[str, ...]
    action: Literal["fast", "skip"] | None  # None: no marker
    argument: str  # fast: the appended ARGS; skip: the reason

    @property
    def where(self) -> str:
        return f"{self.path.name}:{self.line}"

    @property
    def is_command_block(self) -> bool:
        return self.language in COMMAND_LANGUAGES

    def commands(self) -> list[str]:
        """The block's commands, continuation lines joined, comments and prompts stripped."""
        commands, pending = [], ""
        for raw in self.body:
            line = raw.rstrip()
            if not self.is_command_block:  # output: only a "$ " transcript line is a command
                if line.startswith("$ "):
                    commands.append(_strip_comment(line[2:]))
                continue
            if line.startswith("$ "):
                line = line[2:]
            if line.endswith("\\"):
                pending += line[:-1] + " "
                continue
            command = _strip_comment(pending + line)
            pending = ""
            if command:
                commands.append(command)
        if pending.strip():
            commands.append(_strip_comment(pending))
        return commands

    def runnable(self) -> list[str]:
        """The commands as the docs test runs them (``fast`` ARGS appended)."""
        extra = shlex.split(self.argument) if self.action == "fast" else []
        return [shlex.join(shlex.split(command) + extra) for command in self.commands()]


def _strip_comment(line: str) -> str:
    try:
        return shlex.join(shlex.split(line, comments=True))
    except ValueError:  # unbalanced quotes: leave it to the checks to report
        return line.strip()


def extract(path: Path, text: str | None = None) -> list[Block]:
    """Every fenced block of a markdown file, with the marker before it (if any)."""
    lines = (path.read_text(encoding="utf-8") if text is None else text).splitlines()
    blocks: list[Block] = []
    index = 0
    while index < len(lines):
        opening = FENCE.match(lines[index])
        if not opening:
            index += 1
            continue
        end = index + 1
        while end < len(lines) and not re.match(r"^\s*```\s*$", lines[end]):
            end += 1
        action, argument = _marker_before(lines, index)
        indent = len(opening.group(1))
        body = tuple(line[indent:] if line[:indent].isspace() else line for line in lines[index + 1:end])
        blocks.append(Block(path, index + 1, opening.group(2).lower(), body, action, argument))
        index = end + 1
    return blocks


def _marker_before(lines: list[str], fence: int) -> tuple[Literal["fast", "skip"] | None, str]:
    previous = fence - 1
    while previous >= 0 and not lines[previous].strip():
        previous -= 1
    found = MARKER.match(lines[previous]) if previous >= 0 else None
    if not found:
        return None, ""
    return ("fast" if found.group(1) == "fast" else "skip"), found.group(2)


def problems(block: Block) -> list[str]:
    """What is wrong with a block: an unmarked command block, a skip without reason, a venv-only command."""
    found: list[str] = []
    if block.is_command_block and block.action is None:
        found.append(f"{block.where}: a {block.language} block without <!-- run: fast [ARGS] --> "
                     "or <!-- run: skip REASON --> before it")
    if block.action == "skip" and len(block.argument) < 8:
        found.append(f"{block.where}: <!-- run: skip --> needs its reason (hardware, long run, docker, ...)")
    if block.action is not None and not block.is_command_block:
        found.append(f"{block.where}: a run marker before a block tagged {block.language or 'nothing'} "
                     f"(tag it one of {sorted(COMMAND_LANGUAGES)})")
    if not block.is_command_block:
        for line in block.body:
            if line.startswith(("./run ", ".venv/bin/", *(f"{name} " for name in VENV_ONLY))):
                found.append(f"{block.where}: an untagged block holds the command {line.strip()!r}: "
                             "tag the block bash and mark it")
                break
    for command in block.commands():
        found += [f"{block.where}: {issue}" for issue in command_problems(command)]
        if block.action == "fast":
            operators = SHELL_OPERATORS.intersection(shlex.split(command))
            if operators:
                found.append(f"{block.where}: {command!r}: the docs test runs one plain command per line "
                             f"(no {' '.join(sorted(operators))})")
    return found


def command_problems(command: str) -> list[str]:
    """A command that needs an activated venv (``python -m``, ``humanfollow ...``, ``pytest``)."""
    words = [w for w in command.split() if not re.match(r"^[A-Z_][A-Z0-9_]*=", w)]  # VAR=value prefixes
    if words and words[0] in VENV_ONLY:
        replacement = "./run" if words[0] == "humanfollow" else f".venv/bin/{words[0]}"
        return [f"{command!r} needs an activated venv: write {replacement} {' '.join(words[1:])}"[:200]]
    return []


def inline_problems(path: Path, text: str | None = None) -> list[str]:
    """Inline `code` in prose that is a venv-only command (``python -m x`` rather than ``.venv/bin/python -m x``)."""
    lines = (path.read_text(encoding="utf-8") if text is None else text).splitlines()
    found: list[str] = []
    inside = False
    for number, line in enumerate(lines, 1):
        if FENCE.match(line) or re.match(r"^\s*```\s*$", line):
            inside = not inside
            continue
        if inside:
            continue
        for code in INLINE_CODE.findall(line):
            words = code.split()
            if len(words) >= 2 and words[0] in VENV_ONLY:
                found.append(f"{path.name}:{number}: `{code}` needs an activated venv")
    return found


def documents(root: Path) -> list[Path]:
    """The README, then docs/*.md in name order (the order the docs test runs their blocks)."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


INDENTED_COMMAND = re.compile(r"^ {4}(\./run |\.venv/bin/|(python3?|pip|pytest|humanfollow) )")


def indented_problems(path: Path, text: str | None = None) -> list[str]:
    """A command in an indented code block, which the docs test cannot see: fence it and mark it."""
    lines = (path.read_text(encoding="utf-8") if text is None else text).splitlines()
    found, inside = [], False
    for number, line in enumerate(lines, 1):
        if FENCE.match(line):
            inside = not inside
        elif not inside and INDENTED_COMMAND.match(line) and number > 1 and not lines[number - 2].strip():
            found.append(f"{path.name}:{number}: an indented command block: fence it (```bash) and mark it")
    return found
