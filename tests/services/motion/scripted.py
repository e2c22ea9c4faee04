"""Pieces of the scripted 1-D and turning loops the controller tests drive (no processes)."""

from __future__ import annotations

from services.motion.controller import Observation
from shared.geometry import PlanarPoint


def obs(t: float, x: float, y: float = 0.0, pl: int = 0, track_id: int = 1) -> Observation:
    """A track of the person at ``(x, y)`` in the robot frame, captured and received at ``t`` s."""
    return Observation(int(round(t * 1e9)), t, pl, track_id, PlanarPoint(x, y))  # type: ignore[arg-type]


def base_response(current: float, command: float, up: float, down: float, dt: float) -> float:
    """A base's speed one step later: towards ``command`` by at most ``up * dt`` when rising and
    ``down * dt`` when falling (signed, as a base's own rate limits act)."""
    return current + max(-down * dt, min(up * dt, command - current))
