"""``motion``: follow the tracked person (TargetTrack -> VelocityCommand)."""

from __future__ import annotations

from collections.abc import Sequence

from services.motion.core import MotionCore, MotionSettings
from services.motion.service import run_motion
from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime


def _run(rt: ServiceRuntime, settings: MotionSettings) -> None:
    run_motion(MotionCore(settings), rt.bus, rt.stopping, rt.counters)


NODE = Node(
    name="motion", summary="Follow the tracked person: TargetTrack in, VelocityCommand out.",
    settings=MotionSettings, run=_run,
    inputs=(Input("tracks", "latest"), Input("frames", "callback", optional=True)), outputs=("cmd_vel",),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
