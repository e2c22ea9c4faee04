"""The motion-consistency rule (issue 19) as a pure core, on scripted sightings."""

from __future__ import annotations

import math

import numpy as np

from services.tracker.credibility import Credibility
from services.tracker.credibility_motion import (
    ConsistencySettings,
    MotionConsistency,
    Sighting,
    bearing_of,
    central_foreground_share,
    foreground_share,
)
from services.tracker.credibility_settings import CredibilitySettings

DT = 1.0 / 30.0
SETTINGS = ConsistencySettings()


def walk(bearing: callable, depth: callable, seconds: float, noise: float = 0.0, seed: int = 0) -> list[Sighting]:
    rng = np.random.default_rng(seed)
    return [Sighting(bearing(i * DT) + noise * 0.01 * rng.standard_normal(),
                     depth(i * DT) + noise * 0.015 * rng.standard_normal()) for i in range(int(seconds / DT))]


def verdicts(sightings: list[Sighting]) -> list[bool]:
    filt = MotionConsistency(SETTINGS)
    return [filt.check(s, i * DT).consistent for i, s in enumerate(sightings)]


def test_walking_turning_and_stopping_people_are_consistent() -> None:
    steady = walk(lambda t: 0.3 * math.sin(t), lambda t: 1.2 + 0.1 * math.sin(2 * t), 6.0, noise=1.0)
    assert all(verdicts(steady))
    # the robot starts turning at 4 rad/s^2 up to 2 rad/s while she walks off at 1.2 m/s
    turning = walk(lambda t: -min(2.0 * t * t, 0.5 + 2.0 * (t - 0.5)) if t < 1.5 else -2.5,
                   lambda t: 1.2 + 1.2 * t if t < 1.0 else 2.4, 2.0, noise=1.0, seed=1)
    assert all(verdicts(turning))
    # she stops dead from 1.2 m/s (depth rate -> 0 at once) while the robot brakes at 1 m/s^2
    stop = walk(lambda t: 0.0, lambda t: 1.5 - 0.6 * (t - 1.0) ** 2 if t > 1.0 else 1.5, 2.0, noise=1.0, seed=2)
    assert all(verdicts(stop))


def test_a_depth_step_under_the_old_jump_limit_is_inconsistent_at_once() -> None:
    """The look-alike crossing 0.7 m in front: the box's depth falls by 0.45 m in one frame."""
    sightings = walk(lambda t: 0.0, lambda t: 1.2, 2.0, noise=1.0)
    sightings[40] = Sighting(0.0, 0.75)
    result = verdicts(sightings)
    assert result[40] is False and all(result[:40])


def test_a_box_jumping_sideways_onto_another_person_is_inconsistent() -> None:
    sightings = walk(lambda t: 0.1, lambda t: 1.5, 2.0, noise=1.0)
    sightings[30] = Sighting(0.1 + 0.25, 1.5)
    assert verdicts(sightings)[30] is False


def test_a_nearer_surface_over_the_box_is_suspicious() -> None:
    depth = np.full((120, 160), 2000, np.uint16)
    box = (40.0, 20.0, 40.0, 80.0)
    assert foreground_share(depth, box, 0.001, 2.0, SETTINGS.foreground_gap_m) == 0.0
    depth[20:100, 40:56] = 900                        # his shoulder covers 40 % of the box
    share = foreground_share(depth, box, 0.001, 2.0, SETTINGS.foreground_gap_m)
    assert 0.35 < share < 0.45
    assert foreground_share(depth, box, 0.001, -1.0, SETTINGS.foreground_gap_m) == 0.0
    filt = MotionConsistency(SETTINGS)
    assert filt.check(Sighting(0.0, 2.0, share), 0.0).suspicious


def test_bearing_is_left_positive() -> None:
    assert bearing_of(100.0, 319.5, 575.0) > 0 > bearing_of(500.0, 319.5, 575.0)


def test_an_inconsistent_sighting_gives_pl_1_at_once_whatever_the_psr() -> None:
    cred = Credibility(CredibilitySettings())
    pls = []
    for i in range(60):
        depth = 1.2 if i < 40 else 0.75              # under depth_jump_m (0.5) from 1.2
        pls.append(cred.update(20.0, depth, i * DT, Sighting(0.0, depth)).pl)
    assert pls[:40] == [0] * 40 and pls[40] == 1
    # without the sighting (the old rules) the same depth stays PL 0
    old = Credibility(CredibilitySettings())
    assert all(old.update(20.0, 1.2 if i < 40 else 0.75, i * DT).pl == 0 for i in range(60))


def test_a_suspicious_frame_does_not_become_the_depth_reference() -> None:
    cred = Credibility(CredibilitySettings())
    for i in range(20):
        cred.update(20.0, 1.2, i * DT, Sighting(0.0, 1.2))
    assessment = cred.update(20.0, 1.25, 20 * DT, Sighting(0.0, 1.25, foreground=0.5))
    assert assessment.suspicious and assessment.pl == 0
    assert cred.reference_depth_m == 1.2


def test_the_tracker_learns_no_frame_with_someone_in_front_of_the_box() -> None:
    from services.tracker.following import Following, FollowingSettings
    from tests.services.tracker.test_following import IMAGE, TrackerFactory

    clear = np.full((120, 160), 2000, np.uint16)
    crossed = clear.copy()
    crossed[30:70, 40:45] = 800                        # his arm over a quarter of the box (not its centre)
    following = Following(FollowingSettings(), TrackerFactory([10.0] * 12))
    following.start(IMAGE, (40.0, 30.0, 20.0, 40.0), clear)
    frames = [clear] * 6 + [crossed] * 3 + [clear] * 3
    verdicts = [following.step(IMAGE, 0.1 * i, d) for i, d in enumerate(frames)]
    assert [v.learned for v in verdicts] == [True] * 6 + [False] * 3 + [True] * 3
    assert all(v.assessment.pl == 0 for v in verdicts)


def test_the_central_share_counts_only_what_is_in_front_of_her_where_her_depth_is_read() -> None:
    depth = np.full((120, 160), 1100, np.uint16)
    box = (40.0, 20.0, 40.0, 80.0)                     # central region: columns 50-70, rows 40-80
    assert central_foreground_share(depth, box, 0.001, 1.1, SETTINGS.centre_gap_m, 0.5) == 0.0
    depth[:, 60:80] = 1040                             # 0.06 m in front of her: her own body's relief
    assert central_foreground_share(depth, box, 0.001, 1.1, SETTINGS.centre_gap_m, 0.5) == 0.0
    depth[:, 60:80] = 980                              # his near side, 0.12 m in front of her
    share = central_foreground_share(depth, box, 0.001, 1.1, SETTINGS.centre_gap_m, 0.5)
    assert 0.45 < share < 0.55
    assert foreground_share(depth, box, 0.001, 1.1, SETTINGS.foreground_gap_m) == 0.0   # under the 0.2 m gap
    assert central_foreground_share(depth, box, 0.001, -1.0, SETTINGS.centre_gap_m, 0.5) == 0.0


def test_a_surface_coming_in_front_of_the_box_centre_is_inconsistent_but_one_that_stays_is_not() -> None:
    """Seed 3 of lookalike_crossing: her depth steady, his near side 0.1 m in front of her covers
    0.10 then 0.31 of the central region; the depth innovation and the 0.2 m suspicion miss it."""
    coming = [0.0] * 40 + [0.1, 0.31]
    filt = MotionConsistency(SETTINGS)
    result = [filt.check(Sighting(0.0, 1.08, 0.0, c), i * DT) for i, c in enumerate(coming)]
    assert all(v.consistent for v in result[:41]) and not result[41].consistent
    assert math.isclose(result[41].centre_rise, 0.31)
    backpack = [0.4] * 60                                # seen from behind, in front of her all along
    filt = MotionConsistency(SETTINGS)
    assert all(filt.check(Sighting(0.0, 1.08, 0.0, c), i * DT).consistent for i, c in enumerate(backpack))
    slow = [min(0.5, 0.005 * i) for i in range(100)]     # 0.15 per s: a door frame the robot turns past
    filt = MotionConsistency(SETTINGS)
    assert all(filt.check(Sighting(0.0, 1.08, 0.0, c), i * DT).consistent for i, c in enumerate(slow))


def test_following_stops_on_the_frame_a_nearer_person_reaches_the_box_centre() -> None:
    from services.tracker.following import Following, FollowingSettings
    from tests.services.tracker.test_following import IMAGE, TrackerFactory

    clear = np.full((120, 160), 1100, np.uint16)
    box = (40.0, 30.0, 40.0, 60.0)                       # central region: columns 50-70
    frames = [clear] * 8
    for edge in (72, 66, 62):                            # his near side at 0.98 m slides in from the right
        crossed = clear.copy()
        crossed[:, edge:] = 980
        frames.append(crossed)
    following = Following(FollowingSettings(), TrackerFactory([10.0] * 20))
    following.start(IMAGE, box, clear)
    pls = [following.step(IMAGE, 0.033 * (i + 1), d).assessment.pl for i, d in enumerate(frames)]
    # 0.2 of the centre at 66, 0.4 at 62 (her median depth still 1.1 m: only the new rule sees him)
    assert pls == [0] * 10 + [1]
