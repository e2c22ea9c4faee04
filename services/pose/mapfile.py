"""The map drawn under the routes, from the simulator's map YAML (``services/sim/maps``).

The file format and its parser belong to the simulator (``services.sim.world``); this module only
turns a parsed map into 2-D outlines: walls as segments, pillars and box furniture as polygons.
"""

from __future__ import annotations

import math
from pathlib import Path

from services.pose.routemap import MapOutline


def circle(cx: float, cy: float, radius: float, sides: int = 24) -> tuple[tuple[float, float], ...]:
    return tuple((cx + radius * math.cos(2 * math.pi * k / sides), cy + radius * math.sin(2 * math.pi * k / sides))
                 for k in range(sides))


def rectangle(cx: float, cy: float, length: float, width: float, yaw: float) -> tuple[tuple[float, float], ...]:
    c, s = math.cos(yaw), math.sin(yaw)
    corners = ((-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2), (-length / 2, width / 2))
    return tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in corners)


def load_outline(name_or_path: str | Path) -> MapOutline:
    """A map by path or by simulator map name -> what the route map draws."""
    from services.sim.world import load_map  # the simulator owns the format

    world = load_map(name_or_path)
    walls = tuple((w.start, w.end) for w in world.walls if w.base_m < 0.5)
    obstacles = tuple(circle(p.at[0], p.at[1], p.radius_m) for p in world.pillars) + tuple(
        rectangle(b.at[0], b.at[1], b.size_m[0], b.size_m[1], math.radians(b.yaw_deg)) for b in world.boxes)
    return MapOutline(walls=walls, obstacles=obstacles, name=world.name)
