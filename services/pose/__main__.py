"""``pose``: the tracked person in the map frame (TargetPose) and the route map PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

from services.motion.camera_args import add_camera_arguments, camera_from_args
from services.pose.core import PoseCore, PoseSettings
from services.pose.mapfile import load_outline
from services.pose.service import BusPoseSource, PoseService, run_pose
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pose", description=__doc__)
    add_bus_arguments(parser)
    add_camera_arguments(parser)
    defaults = PoseSettings()
    group = parser.add_argument_group("pose")
    group.add_argument("--source", choices=("slam", "odometry", "truth"), default="slam",
                       help="robot pose: SLAM pose, base odometry, or the simulator's truth (default %(default)s)")
    group.add_argument("--match-tolerance", type=float, default=defaults.match_tolerance_s,
                       help="s a track may lie outside the pose history (default %(default)s)")
    group.add_argument("--route-map", type=Path, help="write the route map PNG here (periodically and at exit)")
    group.add_argument("--route-map-every", type=float, default=10.0, help="s between route map updates")
    group.add_argument("--map", type=Path, help="map YAML (the simulator's format) to draw under the routes")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    intrinsics, mount = camera_from_args(args)
    settings = PoseSettings(intrinsics=intrinsics, mount=mount, match_tolerance_s=args.match_tolerance)
    outline = load_outline(args.map) if args.map else None
    with ServiceRuntime("pose", bus_settings_from_args(args)) as rt:
        service = PoseService(PoseCore(settings), counters=rt.counters)
        run_pose(service, BusPoseSource(rt.bus, args.source), rt.bus, rt.stopping,
                 route_map=args.route_map, outline=outline, route_map_every_s=args.route_map_every,
                 counters=rt.counters)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
