"""Controller-in-the-loop benchmark: the simulator's base driven by the motion core, in-process.

    python -m lab.motion.loopbench --scenario short_disappearance [--seed 1] [--out DIR]

The tracker is replaced by an oracle built from the simulator's ground truth (box centre of the
target's upper body, the measured depth image at that point, PL = 0 while at least
``--min-visible`` of the target is visible, else 1), so the figures isolate the controller and
the base dynamics from tracking errors. Sim time is the clock: one frame period per step, the
command computed right after each frame and applied by the base from the next step on (the
motion service's behaviour with a zero-latency tracker). Prints the metrics table; ``--out``
also writes the route map.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from lab.report.metrics import MetricSettings, Received, compute_metrics
from lab.report.table import markdown_table
from services.motion.core import MotionCore, MotionSettings
from services.pose.core import RoutePoint
from services.pose.routemap import render_route_map
from shared.schemas import Box, GroundTruth, PersonLost, RGBDFrame, TargetTrack, VelocityCommand

if TYPE_CHECKING:
    from services.sim.simulation import Simulation


def oracle_track(frame: RGBDFrame, truth: GroundTruth, seq: int, min_visible: float) -> TargetTrack | None:
    """What a perfect tracker would publish for this frame (None while the target is out of view)."""
    box = truth.target_box
    if box is None:
        return None
    upper = Box(x=box.x + 0.2 * box.w, y=box.y + 0.12 * box.h, w=0.6 * box.w, h=0.3 * box.h)
    u, v = upper.center
    depth = -1.0
    if frame.depth is not None:
        row = min(max(int(v), 0), frame.depth.shape[0] - 1)
        col = min(max(int(u), 0), frame.depth.shape[1] - 1)
        patch = frame.depth[max(row - 3, 0):row + 4, max(col - 3, 0):col + 4]
        valid = patch[patch > 0]
        if valid.size:
            depth = float(sorted(valid.tolist())[valid.size // 2]) * frame.intrinsics.depth_scale
    pl: PersonLost = 0 if truth.visible_fraction >= min_visible and depth > 0 else 1
    return TargetTrack(stamp_ns=frame.stamp_ns, seq=seq, frame_seq=frame.seq, track_id=0, box=upper,
                       center=(u, v), depth_m=depth, psr=10.0 if pl == 0 else 3.0, psr_aver=10.0, pl=pl,
                       learned=pl == 0, latency_ms=0.0)


def run(scenario_name: str, seed: int, settings: MotionSettings, min_visible: float) -> tuple[
        Simulation, list[Received[GroundTruth]], list[Received[TargetTrack]], list[Received[VelocityCommand]],
        list[tuple[int, int]]]:
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import SimSettings, Simulation

    sim = Simulation(get_scenario(scenario_name), seed, SimSettings(), closed_loop=True)
    core = MotionCore(settings)
    truth: list[Received[GroundTruth]] = []
    tracks: list[Received[TargetTrack]] = []
    commands: list[Received[VelocityCommand]] = []
    frames: list[tuple[int, int]] = []
    for step in sim.run():
        now_ns = step.frame.stamp_ns
        frames.append((now_ns, now_ns))
        truth.append(Received(now_ns, step.truth))
        track = oracle_track(step.frame, step.truth, step.index + 1, min_visible)
        if track is not None:
            tracks.append(Received(now_ns, track))
            core.on_track(track, now_ns / 1e9)
        out = core.command(now_ns / 1e9)
        sim.command(out.linear, out.angular)
        commands.append(Received(now_ns, VelocityCommand(stamp_ns=out.source_stamp_ns, seq=step.index + 1,
                                                         linear=out.linear, angular=out.angular, reason=out.reason)))
    return sim, truth, tracks, commands, frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="loopbench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", help="scenario name (repeatable; default: all five)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--min-visible", type=float, default=0.5, help="oracle PL = 0 from this visible share")
    parser.add_argument("--feedforward-gain", type=float, default=None, help="override the controller's")
    parser.add_argument("--follow-distance", type=float, default=None, help="override the controller's, m")
    parser.add_argument("--out", type=Path, help="write <out>/<scenario>_route_map.png")
    args = parser.parse_args(argv)
    from services.sim.scenarios import SCENARIOS

    settings = MotionSettings()
    overrides = {name: value for name, value in (("feedforward_gain", args.feedforward_gain),
                                                 ("follow_distance_m", args.follow_distance)) if value is not None}
    controller = settings.controller.model_validate({**settings.controller.model_dump(), **overrides})
    settings = settings.model_copy(update={"controller": controller})
    results = {}
    for name in args.scenario or list(SCENARIOS):
        sim, truth, tracks, commands, frames = run(name, args.seed, settings, args.min_visible)
        results[name] = compute_metrics(truth, tracks, commands, frames, MetricSettings(
            follow_distance_m=settings.controller.follow_distance_m, intrinsics=settings.intrinsics,
            mount=settings.mount))
        if args.out:
            robot = [RoutePoint(r.msg.stamp_ns, r.msg.robot.x, r.msg.robot.y, r.msg.robot.yaw)
                     for r in truth if r.msg.robot]
            person = [RoutePoint(r.msg.stamp_ns, p.x, p.y) for r in truth for p in r.msg.people if p.is_target]
            from services.pose.mapfile import load_outline

            render_route_map(robot, person, args.out / f"{name}_route_map.png", load_outline(sim.scenario.map_name),
                             f"Controller in the loop (oracle tracker) — {name}")
    sys.stdout.write(markdown_table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
