"""The tracker core is a plug point: chosen by name in FollowingSettings, any TrackerCore will do."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from services.tracker.cores import DEFAULT_TRACKER, TRACKERS, tracker_factory
from services.tracker.following import Following, FollowingSettings
from tests.services.tracker.fakes import TrackerFactory

IMAGE = np.zeros((120, 160, 3), np.uint8)


def test_a_core_registered_by_name_is_the_one_following_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    factory = TrackerFactory([10.0])
    monkeypatch.setitem(TRACKERS, "scripted", lambda settings: factory)
    following = Following(FollowingSettings(tracker="scripted"))
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0))
    verdict = following.step(IMAGE, stamp_s=0.1)
    following.start(IMAGE, (50.0, 30.0, 20.0, 40.0))  # a re-init builds a fresh core
    assert len(factory.made) == 2
    assert factory.made[0].calls == ["initialize", "track", "learn"]
    assert factory.made[0].scale_estimated == [True]  # the keyword Following passes arrives
    assert verdict.learned and verdict.box == (40.0, 30.0, 20.0, 40.0)


def test_an_unknown_tracker_name_is_refused_with_the_known_ones() -> None:
    with pytest.raises(ValidationError, match="unknown tracker 'nope': known are eco"):
        FollowingSettings(tracker="nope")
    with pytest.raises(ValueError, match="unknown tracker"):
        tracker_factory("nope")


def test_the_default_core_is_eco_hc() -> None:
    from services.tracker.eco import EcoTracker

    assert FollowingSettings().tracker == DEFAULT_TRACKER == "eco"
    make = tracker_factory(DEFAULT_TRACKER)
    first, second = make(), make()
    assert isinstance(first, EcoTracker) and first is not second


def test_the_tracker_node_configures_its_core() -> None:
    from services.tracker.__main__ import TrackerNodeSettings
    from services.tracker.eco import EcoSettings, EcoTracker

    node = TrackerNodeSettings(eco=EcoSettings(learning_rate=0.02))
    core = tracker_factory(node.following.tracker, node)()
    assert isinstance(core, EcoTracker) and core.settings is node.eco
