"""The tracker cores the service can run, chosen by name (``FollowingSettings.tracker``).

A core is anything that implements :class:`services.tracker.following.TrackerCore`; the type
checker holds every loader here to it. ``TRACKERS`` maps a name to a loader: it imports the
core's module (ECO-HC builds tables and FFT plans on import, which a settings check should not pay
for), takes the core's own settings from the node's settings (``eco`` for ECO-HC; ``None``: the
core's defaults) and returns the factory ``Following`` calls for a fresh core at every
(re-)initialisation. To add a core, add its loader under a new name and its settings to the node.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # following.py validates its settings against TRACKERS: no import back at run time
    from services.tracker.eco.settings import EcoSettings
    from services.tracker.following import TrackerCore

DEFAULT_TRACKER = "eco"


class CoreSettings(Protocol):
    """Where the loaders find each core's settings (the tracker node's settings)."""

    @property
    def eco(self) -> EcoSettings: ...


def _eco(settings: CoreSettings | None) -> Callable[[], TrackerCore]:
    from services.tracker.eco import EcoSettings, EcoTracker

    eco = EcoSettings() if settings is None else settings.eco
    return lambda: EcoTracker(eco)


TRACKERS: dict[str, Callable[[CoreSettings | None], Callable[[], TrackerCore]]] = {"eco": _eco}
"""Loaders of tracker core factories by name: ``eco`` is ECO-HC (``services.tracker.eco``)."""


def check_tracker(name: str) -> str:
    """``name`` if a core is registered under it; ValueError naming the known ones otherwise."""
    if name not in TRACKERS:
        raise ValueError(f"unknown tracker {name!r}: known are {', '.join(sorted(TRACKERS))}")
    return name


def tracker_factory(name: str, settings: CoreSettings | None = None) -> Callable[[], TrackerCore]:
    """Load the core registered as ``name`` (configured from ``settings``) and return its factory."""
    return TRACKERS[check_tracker(name)](settings)
