"""Build the report folder of one recording: metrics table, route map, indicators, contact sheet."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from lab.report.contact import annotate, contact_sheet, pick_stamps, write_png
from lab.report.loading import Streams, load_frames, load_streams
from lab.report.metrics import DEFAULT_METRIC_SETTINGS, Metrics, MetricSettings, compute_metrics
from lab.report.table import markdown_table
from services.pose.core import PoseCore, PoseSettings, Route, RoutePoint
from services.pose.routemap import MapOutline, render_route_map
from shared.schemas import RobotPose, TargetTrack, VelocityCommand

log = logging.getLogger("humanfollow.report")


def routes(streams: Streams, settings: MetricSettings) -> tuple[list[RoutePoint], list[RoutePoint], list[RoutePoint]]:
    """(robot, predicted person, true person) routes in the map frame.

    The robot path is the recorded SLAM pose, else odometry, else the simulator's truth; the
    predicted person route is the pose service's TargetPose with PL = 0, else recomputed from the
    tracks and that robot path with the same back-projection.
    """
    by_source: dict[str, list[RobotPose]] = {}
    for received in streams.robot_poses:
        by_source.setdefault(received.msg.source, []).append(received.msg)
    preferred = next((name for name in ("slam", "truth", "odometry") if name in by_source), None)
    if preferred is not None:  # one source only: SLAM (map frame) and odometry (odom frame) differ
        robot_poses = by_source[preferred]
    else:
        robot_poses = [r.msg.robot.model_copy(update={"stamp_ns": r.msg.stamp_ns})
                       for r in streams.truth if r.msg.robot is not None]
    robot = [RoutePoint(p.stamp_ns, p.x, p.y, p.yaw) for p in robot_poses]
    if streams.target_poses:
        route = Route(min_step_m=0.05, max_points=10**6, max_speed_mps=3.0)
        for r in streams.target_poses:
            if r.msg.pl == 0:
                route.add(RoutePoint(r.msg.stamp_ns, r.msg.map_x, r.msg.map_y))
        person = route.points
    else:
        core = PoseCore(PoseSettings(intrinsics=settings.intrinsics, mount=settings.mount, max_pose_age_s=1e9))
        events: list[tuple[int, int, RobotPose | TargetTrack]] = sorted(
            [(p.stamp_ns, 0, p) for p in robot_poses] + [(t.msg.stamp_ns, 1, t.msg) for t in streams.tracks],
            key=lambda e: (e[0], e[1]))
        for _, _, message in events:  # a pose before a track of the same stamp
            if isinstance(message, RobotPose):
                core.on_robot_pose(message, 0.0)
            else:
                core.on_track(message, 0.0)
        person = list(core.person_route.points)
    true_person = [RoutePoint(r.msg.stamp_ns, p.x, p.y) for r in streams.truth for p in r.msg.people if p.is_target]
    return robot, person, true_person


def other_people(streams: Streams) -> dict[str, list[RoutePoint]]:
    """The routes of everybody but the target, from the simulator's ground truth."""
    found: dict[str, list[RoutePoint]] = {}
    for r in streams.truth:
        for p in r.msg.people:
            if not p.is_target:
                found.setdefault(p.person_id, []).append(RoutePoint(r.msg.stamp_ns, p.x, p.y))
    return found


def write_contact_sheet(recording: Path, streams: Streams, out: Path, count: int = 16) -> Path | None:
    track_stamps = [r.msg.stamp_ns for r in streams.tracks]
    frame_stamps = {stamp for stamp, _ in streams.frame_receipts}
    candidates = [s for s in track_stamps if s in frame_stamps] or sorted(frame_stamps)
    # the first frame of every PL change (up to a third of the sheet), the rest spread evenly
    changes = [b.msg.stamp_ns for a, b in zip(streams.tracks, streams.tracks[1:])
               if a.msg.pl != b.msg.pl and b.msg.stamp_ns in frame_stamps]
    events = pick_stamps(changes, count // 3)
    wanted = sorted(set(events) | set(pick_stamps(candidates, count - len(events))))
    if not wanted:
        log.warning("report: no frames recorded, no contact sheet")
        return None
    frames = load_frames(recording, set(wanted))
    tracks = {r.msg.stamp_ns: r.msg for r in streams.tracks}
    truth = {r.msg.stamp_ns: r.msg for r in streams.truth}
    commands: dict[int, VelocityCommand] = {}
    for r in streams.commands:
        commands.setdefault(r.msg.stamp_ns, r.msg)
    t0 = min(wanted)
    tiles = [annotate(frames[s], tracks.get(s), truth.get(s), commands.get(s), (s - t0) / 1e9)
             for s in wanted if s in frames]
    return write_png(out, contact_sheet(tiles)) if tiles else None


def build_report(recording: Path, out_dir: Path, settings: MetricSettings = DEFAULT_METRIC_SETTINGS,
                 outline: MapOutline | None = None, scenario: str = "",
                 robot_pose_keys: tuple[str, ...] = ()) -> Metrics:
    """Write ``out_dir``/{metrics.md, metrics.json, route_map.png, indicators.png, contact_sheet.png}."""
    scenario = scenario or recording.stem
    streams = load_streams(recording, robot_pose_keys)  # UnusableRecording before any output
    out_dir.mkdir(parents=True, exist_ok=True)
    for problem in streams.damage:
        log.warning("report: %s", problem)
    metrics = compute_metrics(streams.truth, streams.tracks, streams.commands, streams.frame_receipts, settings,
                              streams.contacts)
    (out_dir / "metrics.md").write_text(f"# {scenario}\n\n" + markdown_table({scenario: metrics}))
    (out_dir / "metrics.json").write_text(json.dumps(metrics.model_dump(), indent=2))
    robot, person, true_person = routes(streams, settings)
    if robot or person:
        render_route_map(robot, person, out_dir / "route_map.png", outline, f"Routes — {scenario}",
                         true_person=true_person, others=other_people(streams))
    try:
        from lab.tracker.indicators import plot_indicators
    except ImportError as error:  # the tracker service is a separate part; the report works without it
        log.warning("report: no indicators plot (%s)", error)
    else:
        if streams.tracks:
            plot_indicators([r.msg for r in streams.tracks], out_dir / "indicators.png",
                            title=f"Indicators — {scenario}")
    write_contact_sheet(recording, streams, out_dir / "contact_sheet.png")
    return metrics
