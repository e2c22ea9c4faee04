"""``replay``: publish a recording back onto the bus (``replay rec.mcap [--rate 1.0 | --lockstep]``)."""

from __future__ import annotations

from collections.abc import Sequence

from services.replay.service import ReplaySettings, run_replay
from shared.node import ANY_KEY, Input, Node, run_node
from shared.runtime import ServiceRuntime


def _run(rt: ServiceRuntime, settings: ReplaySettings) -> int:
    return run_replay(rt.bus, settings, rt.stopping, rt.counters)


NODE = Node(
    name="replay", summary="Publish recordings back onto the bus, in their timing or in lockstep with the tracker.",
    settings=ReplaySettings, run=_run,
    inputs=(Input("tracks", "callback", optional=True),),  # lockstep: the tracker's answer per frame
    outputs=(ANY_KEY,),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
