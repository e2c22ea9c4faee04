"""The tracker cores the service can run, chosen by name (``FollowingSettings.tracker``).

A core is anything that implements :class:`services.tracker.following.TrackerCore`; the type
checker holds every factory here to it. ``TRACKERS`` maps a name to a loader: it imports the
core's module (ECO-HC builds tables and FFT plans on import, which ``--help`` or a settings check
should not pay for) and returns the factory ``Following`` calls for a fresh core at every
(re-)initialisation. To add a core, add its loader under a new name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # following.py validates its settings against TRACKERS: no import back at run time
    from services.tracker.following import TrackerCore

DEFAULT_TRACKER = "eco"


def _eco() -> Callable[[], TrackerCore]:
    from services.tracker.eco import EcoSettings, EcoTracker

    settings = EcoSettings()
    return lambda: EcoTracker(settings)


TRACKERS: dict[str, Callable[[], Callable[[], TrackerCore]]] = {"eco": _eco}
"""Loaders of tracker core factories by name: ``eco`` is ECO-HC (``services.tracker.eco``)."""


def check_tracker(name: str) -> str:
    """``name`` if a core is registered under it; ValueError naming the known ones otherwise."""
    if name not in TRACKERS:
        raise ValueError(f"unknown tracker {name!r}: known are {', '.join(sorted(TRACKERS))}")
    return name


def tracker_factory(name: str) -> Callable[[], TrackerCore]:
    """Load the core registered as ``name`` and return its factory."""
    return TRACKERS[check_tracker(name)]()
