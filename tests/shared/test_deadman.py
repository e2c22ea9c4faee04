"""The base-side deadman core (shared.deadman): when the base must be held at zero."""

from __future__ import annotations

import pytest

from shared.deadman import DEFAULT_TIMEOUT_S, Deadman, DeadmanSettings


def test_engaged_until_the_first_command_and_released_by_it() -> None:
    deadman = Deadman()
    assert deadman.engaged and deadman.check(0.0) is None   # the normal start, not a trip
    assert deadman.on_command(1.0)
    assert not deadman.engaged and deadman.check(1.0) is None


def test_a_silence_longer_than_the_timeout_trips_once_and_a_command_releases() -> None:
    deadman = Deadman(DeadmanSettings(timeout_s=0.3))
    deadman.on_command(10.0)
    assert deadman.check(10.29) is None and not deadman.engaged     # within the limit: still trusted
    reason = deadman.check(10.31)
    assert reason is not None and "no command from motion for 0.31 s" in reason and deadman.engaged
    assert deadman.check(10.5) is None and deadman.engaged            # reported once per engagement
    assert deadman.on_command(10.6) and not deadman.engaged
    assert deadman.check(10.7) is None
    assert deadman.trips == 1


def test_motion_liveliness_going_trips_at_once_and_commands_are_refused_until_it_is_back() -> None:
    deadman = Deadman()
    deadman.on_liveliness(True, 0.0)
    deadman.on_command(0.0)
    deadman.on_liveliness(False, 0.05)
    assert deadman.engaged
    assert deadman.check(0.05) == "motion's liveliness token went"
    assert not deadman.on_command(0.06) and deadman.engaged and deadman.refused == 1
    deadman.on_liveliness(True, 0.5)
    assert deadman.engaged                                            # back, but no command yet
    assert deadman.on_command(0.55) and not deadman.engaged


def test_liveliness_going_while_already_engaged_is_not_a_second_trip() -> None:
    deadman = Deadman()
    deadman.on_command(0.0)
    assert deadman.check(1.0) is not None
    deadman.on_liveliness(False, 1.1)
    assert deadman.check(1.2) is None and deadman.trips == 1


def test_default_timeout_and_validation() -> None:
    assert DeadmanSettings().timeout_s == DEFAULT_TIMEOUT_S == 0.3
    with pytest.raises(ValueError):
        DeadmanSettings(timeout_s=0.0)


def test_a_command_that_arrived_before_the_trip_is_stale_and_refused() -> None:
    deadman = Deadman(DeadmanSettings(timeout_s=0.3))
    deadman.on_command(0.0)
    assert deadman.check(0.4) is not None
    assert not deadman.on_command(1.5, arrived_s=0.35) and deadman.engaged   # queued while blocked
    assert deadman.on_command(1.5, arrived_s=1.45) and not deadman.engaged   # a fresh one
