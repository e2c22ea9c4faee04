"""``report``: the report folder(s) of recorded runs, and the metrics table on stdout.

    python -m lab.report reports/short_disappearance/run.mcap --out reports/short_disappearance/
    python -m lab.report a.mcap b.mcap --out reports/     # one sub-folder per recording
    # (named after the file, or after its folder for .../<scenario>/run.mcap; a folder
    # <scenario>-seed<N> draws the scenario's map)
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from lab.report.build import build_report
from lab.report.loading import UnusableRecording, check_usable
from lab.report.metrics import Metrics, MetricSettings
from lab.report.table import markdown_table, runs_table
from services.pose.routemap import MapOutline
from shared.cli import add_model_arguments, model_flags, model_from_args
from shared.geometry import CameraMount, kinect_intrinsics
from shared.schemas import CameraIntrinsics

log = logging.getLogger("humanfollow.report")


class CameraModel(BaseModel):
    """The camera the recording was made with: the same flags as ``motion`` and ``pose``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    intrinsics: CameraIntrinsics = Field(default_factory=kinect_intrinsics, description="colour camera pinhole model")
    mount: CameraMount = Field(default_factory=CameraMount, description="camera-to-base extrinsics")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recordings", type=Path, nargs="+", help="MCAP recordings (from services.recorder)")
    parser.add_argument("--out", type=Path, required=True, help="report folder (a sub-folder per recording if several)")
    parser.add_argument("--map", help="simulator map name or YAML path to draw under the routes "
                                      "(default: the map of the scenario the recording is named after, if any)")
    parser.add_argument("--follow-distance", type=float, default=MetricSettings().follow_distance_m,
                        help="the motion service's follow distance, m (default %(default)s)")
    parser.add_argument("--robot-pose-key", action="append", default=[],
                        help="robot poses from this key only (default: every robot_pose channel)")
    parser.add_argument("--table", choices=("metrics", "runs"), default="metrics",
                        help="stdout: one column per recording with every metric (default), or one row per "
                             "recording with the goals every scenario judges (for many runs)")
    parser.add_argument("--log-level", default="INFO")
    add_model_arguments(parser, CameraModel, "HF_REPORT", title="camera")
    return parser


def scenario_outline(name: str) -> MapOutline | None:
    """The map of simulator scenario ``name`` (None for other names or without the simulator)."""
    try:
        from services.pose.mapfile import load_outline
        from services.sim.scenarios import ALL_SCENARIOS
    except ImportError:
        return None
    scenario = ALL_SCENARIOS.get(name)
    return None if scenario is None else load_outline(scenario.map_name)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    camera = model_from_args(CameraModel, model_flags(CameraModel, "HF_REPORT"), args)
    settings = MetricSettings(follow_distance_m=args.follow_distance, intrinsics=camera.intrinsics,
                              mount=camera.mount)
    from services.pose.mapfile import load_outline

    fixed_outline = load_outline(args.map) if args.map else None
    results: dict[str, Metrics] = {}
    for recording in args.recordings:
        try:
            check_usable(recording)
        except UnusableRecording as error:
            log.error("report: %s", error)
            return 2
        name = recording.parent.name if recording.stem in ("run", "recording") else recording.stem
        if name in results:
            name = f"{name}-{len(results)}"
        out = args.out if len(args.recordings) == 1 else args.out / name
        outline = fixed_outline if args.map else scenario_outline(re.sub(r"-seed\d+$", "", name))
        try:
            results[name] = build_report(recording, out, settings, outline, name, tuple(args.robot_pose_key))
        except UnusableRecording as error:
            log.error("report: %s", error)
            return 2
        log.info("report: wrote %s", out)
    sys.stdout.write(runs_table(results) if args.table == "runs" else markdown_table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
