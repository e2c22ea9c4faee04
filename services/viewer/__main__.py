"""``viewer``: watch a run live in the browser (http://127.0.0.1:8080/) or in Foxglove (ws://127.0.0.1:8765).

    python -m services.viewer --connect tcp/127.0.0.1:7447 --mode client
    python -m services.viewer --host 0.0.0.0 ...   # reachable from other machines: only on a trusted network
"""

from __future__ import annotations

from collections.abc import Sequence

from services.viewer.service import ViewerSettings, run_viewer
from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime


def _run(rt: ServiceRuntime, settings: ViewerSettings) -> int:
    return run_viewer(rt.bus, settings, rt.stopping, rt.counters)


NODE = Node(
    name="viewer", summary="Watch a run live: a page on :8080 and a Foxglove WebSocket on :8765 (loopback); "
                           "publishes nothing on the bus.",
    settings=ViewerSettings, run=_run,
    inputs=tuple(Input(topic, "callback", optional=True)
                 for topic in ("frames", "tracks", "cmd_vel", "slam_pose", "odometry", "target_pose", "all_health")),
    reads_liveliness=True,
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
