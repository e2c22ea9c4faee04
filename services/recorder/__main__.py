"""``recorder``: record bus traffic to MCAP (``recorder --out rec.mcap [--keys EXPR,EXPR]``)."""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence

from services.recorder.service import RecorderSettings, run_recorder
from shared.node import ANY_KEY, Input, Node, run_node
from shared.runtime import ServiceRuntime


def _run(rt: ServiceRuntime, settings: RecorderSettings) -> int:
    if settings.niceness and hasattr(os, "nice"):
        logging.getLogger("humanfollow.recorder").info("running at niceness +%d", os.nice(settings.niceness))
    return run_recorder(rt.bus, settings, rt.stopping, rt.counters)


NODE = Node(
    name="recorder", summary="Record bus traffic (any keys, default all of the robot) to an MCAP file.",
    settings=RecorderSettings, run=_run, inputs=(Input(ANY_KEY, "callback", optional=True),),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
