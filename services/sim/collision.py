"""A bumper for the simulated base: the robot cannot drive into walls, furniture, pillars or people.

The base is a disc of ``ROBOT_RADIUS_M``. A step that would make it overlap an obstacle is undone
and the base stops dead (as a real bumper would stop it), so a bad controller cannot push the
camera through a wall. When it already overlaps (someone walked into it) it may move, to back off.

:class:`ContactMeter` keeps the score the simulator publishes (``BaseContact`` on ``keys.contact``):
every refused step is a *bump*; the base is *in contact* in a frame when it bumped or its edge is
within ``CONTACT_M`` of anything, and the contact time adds up those frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sim.world import WorldMap

ROBOT_RADIUS_M = 0.25
PERSON_RADIUS_M = 0.25
CONTACT_M = 0.02
"""Edge-to-edge distance at which the base counts as touching (the bumper undoes the step
before the overlap, so a base pushed against a wall rests a few mm short of it)."""


def _segment_distance(px: float, py: float, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    length2 = float(ab @ ab)
    k = 0.0 if length2 == 0 else max(0.0, min(1.0, float((np.array([px, py]) - a) @ ab) / length2))
    closest = a + k * ab
    return math.hypot(px - closest[0], py - closest[1])


@dataclass(frozen=True)
class Clearances:
    """Edge-to-edge distances of a robot disc to the scenery and to people (m, negative: overlap)."""

    nearest_m: float | None
    """to the nearest wall, box, pillar or non-target person"""
    target_m: float | None
    touching: tuple[str, ...]
    """what lies within ``CONTACT_M``: ``wall``, ``box``, ``pillar``, ``person:<id>``"""


class Bumper:
    """Static obstacles of a world as segments and discs, checked against a robot position."""

    def __init__(self, world: WorldMap) -> None:
        self.segments: list[tuple[np.ndarray, np.ndarray]] = [
            (np.array(start, float), np.array(end, float)) for start, end in world.obstacles_2d()]
        self.kinds = ["wall"] * len(self.segments)
        for box in world.boxes:
            for corner, edge_s, _, _ in world.box_faces(box)[:4]:   # the four sides' bottom edges
                self.segments.append((corner[:2].copy(), corner[:2] + edge_s[:2]))
                self.kinds.append("box")
        self.discs = [(p.at[0], p.at[1], p.radius_m) for p in world.pillars]

    def blocked(self, x: float, y: float, people: list[tuple[float, float]]) -> bool:
        """Would a robot centred at (x, y) touch anything?"""
        for a, b in self.segments:
            if _segment_distance(x, y, a, b) < ROBOT_RADIUS_M:
                return True
        for cx, cy, radius in self.discs:
            if math.hypot(x - cx, y - cy) < ROBOT_RADIUS_M + radius:
                return True
        return any(math.hypot(x - px, y - py) < ROBOT_RADIUS_M + PERSON_RADIUS_M for px, py in people)

    def clearances(self, x: float, y: float, people: list[tuple[str, float, float]],
                   target_id: str) -> Clearances:
        """Clearances of a robot centred at (x, y); ``people`` are (id, x, y)."""
        found: list[tuple[float, str]] = [(_segment_distance(x, y, a, b) - ROBOT_RADIUS_M, kind)
                                          for (a, b), kind in zip(self.segments, self.kinds)]
        found += [(math.hypot(x - cx, y - cy) - ROBOT_RADIUS_M - radius, "pillar") for cx, cy, radius in self.discs]
        target = None
        for person_id, px, py in people:
            gap = math.hypot(x - px, y - py) - ROBOT_RADIUS_M - PERSON_RADIUS_M
            if person_id == target_id:
                target = gap
            else:
                found.append((gap, f"person:{person_id}"))
        touching = sorted({what for gap, what in found if gap <= CONTACT_M}
                          | ({f"person:{target_id}"} if target is not None and target <= CONTACT_M else set()))
        nearest = min((gap for gap, _ in found), default=None)
        return Clearances(nearest, target, tuple(touching))


class ContactMeter:
    """Bumps and contact time of one run, frame by frame."""

    def __init__(self) -> None:
        self.bumps = 0
        self.contact_s = 0.0

    def add(self, dt: float, bumped: bool, clearances: Clearances) -> None:
        self.bumps += int(bumped)
        if bumped or clearances.touching:
            self.contact_s += dt
