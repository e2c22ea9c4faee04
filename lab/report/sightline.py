"""Could a turn have shown her? A 2-D line-of-sight check of her longest spell out of view.

    .venv/bin/python -m lab.report.sightline RECORDING [RECORDING ...] --map hall

The judge's "of it outside the camera's field of view" (``lab.report.judge.outside_fov``) says where
her bearing lay, not whether anything stood between her and the camera. This tool adds that, on
the simulator's ground truth and map: for each frame of her longest spell out of view with her
outside the field of view, whether a ray from the camera to her body axis or to either side of it
(``SIDE_M``) passes clear of every wall (a lintel above chest height does not block), pillar, piece
of furniture at least chest high, and the other people (discs of ``PERSON_RADIUS_M``). A clear
frame is one a turn in place could have shown her in; the others needed the robot to move.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from lab.report.judge import CHEST_HEIGHT_M, DEFAULT_MOUNT, commands_in_effect, gone, outside_fov
from shared.schemas import GroundTruth

SIDE_M = 0.2
"""Rays also go to her sides, this far either side of her axis (half a body's width)."""
PERSON_RADIUS_M = 0.22
Point = tuple[float, float]


@dataclass(frozen=True)
class Scene:
    """What blocks a line of sight at chest height: segments and discs (map frame, m)."""

    segments: tuple[tuple[Point, Point], ...]
    discs: tuple[tuple[Point, float], ...]


def scene_of(map_name: str | Path) -> Scene:
    from services.sim.world import load_map  # the simulator owns the map format

    world = load_map(map_name)
    segments = [(w.start, w.end) for w in world.walls if w.base_m < CHEST_HEIGHT_M]
    for b in world.boxes:
        if b.size_m[2] < CHEST_HEIGHT_M:
            continue
        c, s = math.cos(math.radians(b.yaw_deg)), math.sin(math.radians(b.yaw_deg))
        half = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        corners = [(b.at[0] + c * i * b.size_m[0] / 2 - s * j * b.size_m[1] / 2,
                    b.at[1] + s * i * b.size_m[0] / 2 + c * j * b.size_m[1] / 2) for i, j in half]
        segments += [(corners[k], corners[(k + 1) % 4]) for k in range(4)]
    return Scene(tuple(segments), tuple((p.at, p.radius_m) for p in world.pillars))


def _crosses(p: Point, q: Point, a: Point, b: Point) -> bool:
    def side(o: Point, u: Point, v: Point) -> float:
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])
    return side(a, b, p) * side(a, b, q) < 0 and side(p, q, a) * side(p, q, b) < 0


def _passes_through(p: Point, q: Point, centre: Point, radius: float) -> bool:
    dx, dy = q[0] - p[0], q[1] - p[1]
    t = max(0.0, min(1.0, ((centre[0] - p[0]) * dx + (centre[1] - p[1]) * dy) / max(dx * dx + dy * dy, 1e-12)))
    return math.hypot(p[0] + t * dx - centre[0], p[1] + t * dy - centre[1]) < radius


def clear(p: Point, q: Point, scene: Scene, people: Sequence[Point] = ()) -> bool:
    """Whether the segment p-q crosses nothing of ``scene`` and no person disc."""
    if any(_crosses(p, q, a, b) for a, b in scene.segments):
        return False
    discs = list(scene.discs) + [(c, PERSON_RADIUS_M) for c in people]
    return not any(_passes_through(p, q, c, r) for c, r in discs)


def in_sight(truth: GroundTruth, scene: Scene) -> bool | None:
    """Whether any ray from the camera to her axis or sides is clear (None without the poses)."""
    target = next((p for p in truth.people if p.is_target), None)
    r = truth.robot
    if target is None or r is None:
        return None
    camera = (r.x + DEFAULT_MOUNT.forward_m * math.cos(r.yaw) - DEFAULT_MOUNT.left_m * math.sin(r.yaw),
              r.y + DEFAULT_MOUNT.forward_m * math.sin(r.yaw) + DEFAULT_MOUNT.left_m * math.cos(r.yaw))
    nx, ny = camera[1] - target.y, target.x - camera[0]
    norm = max(math.hypot(nx, ny), 1e-9)
    aims = [(target.x + k * SIDE_M * nx / norm, target.y + k * SIDE_M * ny / norm) for k in (0, -1, 1)]
    others = [(p.x, p.y) for p in truth.people if not p.is_target]
    return any(clear(camera, aim, scene, others) for aim in aims)


@dataclass(frozen=True)
class Sightline:
    longest_out_s: float
    outside_fov_s: float
    outside_in_sight_s: float
    """outside the field of view with a clear line of sight: what a turn could have shown"""


def sightline(truth: Sequence[tuple[float, GroundTruth]], scene: Scene) -> Sightline:
    """Her longest spell out of view (sim s), its part outside the view, and of that the part in sight."""
    best = Sightline(0.0, 0.0, 0.0)
    length = outside = seen = 0.0
    for f in commands_in_effect(truth, []):
        if not gone(f.truth):
            length = outside = seen = 0.0
            continue
        length += f.length_s
        if outside_fov(f.truth):
            outside += f.length_s
            seen += f.length_s if in_sight(f.truth, scene) else 0.0
        if length > best.longest_out_s:
            best = Sightline(length, outside, seen)
    return best


def main(argv: Sequence[str] | None = None) -> None:
    from lab.report.loading import load_streams

    parser = argparse.ArgumentParser(prog="python -m lab.report.sightline", description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path, nargs="+", help="MCAP recordings of simulator runs")
    parser.add_argument("--map", default="hall", help="the simulator map (name or file) the runs used")
    args = parser.parse_args(argv)
    scene = scene_of(args.map)
    print("| recording | longest out of view, s | of it outside the view, s | of that in sight, s |")
    print("|---|---|---|---|")
    for path in args.recordings:
        streams = load_streams(path)
        s = sightline([(r.log_ns / 1e9, r.msg) for r in streams.truth], scene)
        print(f"| {path} | {s.longest_out_s:.1f} | {s.outside_fov_s:.1f} | {s.outside_in_sight_s:.1f} |")


if __name__ == "__main__":
    main()
