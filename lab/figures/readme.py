"""Generated figures between markers in a markdown file, so a stale figure shows as a diff.

    <!-- figures:NAME:begin (./run figures) -->
    ...written by ./run figures...
    <!-- figures:NAME:end -->
"""

from __future__ import annotations

import re


def begin(name: str) -> str:
    return f"<!-- figures:{name}:begin (./run figures) -->"


def end(name: str) -> str:
    return f"<!-- figures:{name}:end -->"


def sections(text: str) -> list[str]:
    """Names of the marked sections, in order."""
    return re.findall(r"<!-- figures:([\w-]+):begin \(\./run figures\) -->", text)


def replace(text: str, name: str, body: str) -> str:
    """``text`` with the section ``name`` holding ``body``; ValueError when its markers are missing."""
    start, stop = text.find(begin(name)), text.find(end(name))
    if start < 0 or stop < start:
        raise ValueError(f"no {begin(name)} ... {end(name)} pair: put the two markers where the figures go")
    return text[:start + len(begin(name))] + "\n" + body.strip("\n") + "\n" + text[stop:]


def content(text: str, name: str) -> str:
    start, stop = text.find(begin(name)), text.find(end(name))
    if start < 0 or stop < start:
        raise ValueError(f"no section {name}")
    return text[start + len(begin(name)):stop].strip("\n")
