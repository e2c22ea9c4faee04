"""``pose``: the tracked person in the map frame (TargetPose) and the route map PNG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from services.pose.core import PoseCore, PoseSettings
from services.pose.mapfile import load_outline
from services.pose.service import BusPoseSource, PoseService, SourceName, run_pose
from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime


class PoseNodeSettings(BaseModel):
    """The pose core's settings and where the robot pose and the route map come from and go."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    pose: PoseSettings = Field(default_factory=PoseSettings, description="camera model, matching, routes",
                               json_schema_extra={"cli": "flatten"})
    source: SourceName = Field(default="slam", description="robot pose: SLAM pose, base odometry, or the "
                                                           "simulator's truth")
    route_map: Path | None = Field(default=None, description="write the route map PNG here (periodically, at exit)")
    route_map_every_s: float = Field(default=10.0, gt=0.0, description="seconds between route map updates")
    map: Path | None = Field(default=None, description="map YAML (the simulator's format) drawn under the routes")


def _run(rt: ServiceRuntime, settings: PoseNodeSettings) -> None:
    outline = load_outline(settings.map) if settings.map else None
    service = PoseService(PoseCore(settings.pose), counters=rt.counters)
    run_pose(service, BusPoseSource(rt.bus, settings.source), rt.bus, rt.stopping,
             route_map=settings.route_map, outline=outline, route_map_every_s=settings.route_map_every_s,
             counters=rt.counters)


NODE = Node(
    name="pose", summary="The tracked person in the map frame (TargetPose) and the route map PNG.",
    settings=PoseNodeSettings, run=_run,
    inputs=(Input("tracks"), Input("slam_pose", "callback", optional=True),
            Input("odometry", "callback", optional=True), Input("ground_truth", "callback", optional=True)),
    outputs=("target_pose",),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
