"""The route map (the paper's Fig. 13): person's route in red, robot path in blue, robot
orientation as arrows, over the map's walls. Matplotlib with the Agg backend, no display.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from services.pose.core import RoutePoint  # noqa: E402

Segment = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class MapOutline:
    """What to draw under the routes: wall segments and filled obstacle polygons (map frame, m)."""

    walls: tuple[Segment, ...] = ()
    obstacles: tuple[tuple[tuple[float, float], ...], ...] = ()
    name: str = ""


@dataclass(frozen=True)
class RouteMapStyle:
    arrow_spacing_m: float = 0.5
    """one orientation arrow per this much robot travel (and at least one per 2 s of turning)"""
    arrow_length_m: float = 0.4
    gap_s: float = 0.5
    """a route is drawn broken where consecutive points are further apart in time"""
    size_in: tuple[float, float] = (8.0, 8.0)
    extra_markers: dict[str, tuple[float, float]] = field(default_factory=dict)


def split_at_gaps(points: Sequence[RoutePoint], gap_s: float) -> list[np.ndarray]:
    """Runs of (x, y) with no time gap longer than ``gap_s`` (so absences are not bridged)."""
    if not points:
        return []
    xy = np.array([(p.x, p.y) for p in points], dtype=np.float64)
    stamps = np.array([p.stamp_ns for p in points], dtype=np.int64)
    cuts = np.nonzero(np.diff(stamps) > gap_s * 1e9)[0] + 1
    return [run for run in np.split(xy, cuts) if len(run)]


def arrow_points(points: Sequence[RoutePoint], spacing_m: float, every_s: float = 2.0) -> list[RoutePoint]:
    """Robot poses at least ``spacing_m`` apart (straight line, so pose noise does not crowd
    them), plus one every ``every_s`` while the robot turns on the spot or stands."""
    chosen: list[RoutePoint] = []
    for p in points:
        if not chosen:
            chosen.append(p)
            continue
        last = chosen[-1]
        if math.hypot(p.x - last.x, p.y - last.y) >= spacing_m or (p.stamp_ns - last.stamp_ns) > every_s * 1e9:
            chosen.append(p)
    return chosen


def render_route_map(robot: Sequence[RoutePoint], person: Sequence[RoutePoint], out_path: Path,
                     outline: MapOutline | None = None, title: str = "Route map",
                     style: RouteMapStyle = RouteMapStyle(),
                     true_person: Sequence[RoutePoint] = (),
                     others: Mapping[str, Sequence[RoutePoint]] | None = None) -> Path:
    """Write the PNG at ``out_path`` (parent folders created, written atomically).

    ``true_person`` (the simulator's ground truth, when known) is drawn thin and dashed so the
    predicted red route can be judged against it; ``others`` (everybody else, by id) grey, with
    their start marked and named.
    """
    fig, ax = plt.subplots(figsize=style.size_in, dpi=100)
    try:
        if outline is not None:
            for (x0, y0), (x1, y1) in outline.walls:
                ax.plot([x0, x1], [y0, y1], color="0.25", linewidth=2.5, solid_capstyle="butt")
            for polygon in outline.obstacles:
                ax.fill(*zip(*polygon), color="0.7", edgecolor="0.3")
        for i, run in enumerate(split_at_gaps(true_person, style.gap_s)):
            ax.plot(run[:, 0], run[:, 1], color="salmon", linewidth=1.0, linestyle="--",
                    label="target person (ground truth)" if i == 0 else None)
        for name, route in (others or {}).items():
            for i, run in enumerate(split_at_gaps(route, style.gap_s)):
                ax.plot(run[:, 0], run[:, 1], color="0.45", linewidth=1.2, linestyle=":",
                        label=f"{name} (ground truth)" if i == 0 else None)
            if route:
                ax.plot(route[0].x, route[0].y, "^", color="0.45", markersize=6)
                ax.annotate(name, (route[0].x, route[0].y), textcoords="offset points", xytext=(4, -10), fontsize=8,
                            color="0.3")
        for i, run in enumerate(split_at_gaps(person, style.gap_s)):
            ax.plot(run[:, 0], run[:, 1], color="red", linewidth=1.8,
                    label="target person (predicted)" if i == 0 else None)
        for i, run in enumerate(split_at_gaps(robot, style.gap_s)):
            ax.plot(run[:, 0], run[:, 1], color="blue", linewidth=1.8, label="robot" if i == 0 else None)
        arrows = arrow_points(robot, style.arrow_spacing_m)
        if arrows:
            ax.quiver([p.x for p in arrows], [p.y for p in arrows],
                      [style.arrow_length_m * math.cos(p.yaw) for p in arrows],
                      [style.arrow_length_m * math.sin(p.yaw) for p in arrows],
                      angles="xy", scale_units="xy", scale=1.0, color="midnightblue", width=0.005, headwidth=4.5,
                      zorder=3, label="robot orientation")
            ax.plot(robot[0].x, robot[0].y, "o", color="blue", markersize=8, label="robot start")
        if person:
            ax.plot(person[0].x, person[0].y, "s", color="red", markersize=7, label="person start")
        for name, (x, y) in style.extra_markers.items():
            ax.plot(x, y, "x", color="black", markersize=8)
            ax.annotate(name, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("map x (m)")
        ax.set_ylabel("map y (m)")
        ax.set_title(title if outline is None or not outline.name else f"{title} — {outline.name}")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        out_path = Path(out_path)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        partial = out_path.with_name(out_path.name + ".part.png")
        fig.savefig(partial, bbox_inches="tight")
        partial.replace(out_path)
    finally:
        plt.close(fig)
    return out_path
