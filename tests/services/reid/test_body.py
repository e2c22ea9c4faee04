"""The body descriptor on rendered people, and the margin rule that refuses a look-alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.reid.body import BodyLook, BodyScore, BodySettings, colour_histogram, describe
from services.reid.bodymatch import BodyGallery, BodyMatcher, MatchSettings
from services.reid.people import PeopleSettings, PersonSegment, find_people
from shared.geometry import CameraMount
from tests.services.reid.people_studio import PeopleStudio, Placed, depth_m, looks

LOOK = BodySettings()
MATCH = MatchSettings()
POSES = [(2.0, 0.0, 180.0), (3.0, -0.2, 0.0), (2.5, -0.3, 90.0), (3.5, 0.0, 45.0), (1.6, 0.1, -60.0)]
"""x, y, yaw of the person: facing the robot, back-turned, side-on, three-quarter, close (clear of the
pillar at (3, 0.6): a person touching it is one segment with it, too tall for a person)."""


@pytest.fixture(scope="module")
def studio() -> PeopleStudio:
    return PeopleStudio()


def segments(studio: PeopleStudio, people: list[Placed], gait: float = 0.0) -> list[PersonSegment]:
    frame = studio.frame(people, gait=gait)
    return find_people(depth_m(frame), frame.rgb, frame.intrinsics, CameraMount(), PeopleSettings())


def one(studio: PeopleStudio, person: Placed, gait: float = 0.0) -> PersonSegment:
    found = segments(studio, [person], gait)
    assert len(found) == 1, f"{len(found)} person-shaped segments for one person at {person[1:]}"
    return found[0]


@pytest.fixture(scope="module")
def enrolled(studio: PeopleStudio) -> BodyGallery:
    """The target as enrolled: facing the robot 1.8-2.2 m away, standing."""
    gallery = BodyGallery(MATCH, LOOK)
    for x in (1.8, 2.2):
        gallery.add(describe(one(studio, (looks("distractor", "target"), x, 0.0, 180.0)), LOOK), anchor=True)
    return gallery


def test_height_and_shoulders_are_measured_in_metres_whatever_the_pose(studio: PeopleStudio) -> None:
    target = looks("distractor", "target")
    found = [one(studio, (target, x, y, yaw)) for x, y, yaw in POSES]
    heights = [s.top_m for s in found]
    # the simulated person is 1.73 m to the crown; the depth camera sees the hair's top ~5 cm lower
    assert max(heights) - min(heights) < 0.02 and 1.64 < min(heights) < 1.71
    frontal = found[0].shoulder_m
    assert frontal is not None and 0.38 < frontal < 0.52
    taller = one(studio, (target.model_copy(update={"height_scale": 1.06}), 2.5, 0.0, 0.0))
    assert taller.top_m - np.mean(heights) == pytest.approx(0.06 * 1.73, abs=0.025)
    for s in found:   # where it stands, in the robot frame (the camera is 0.1 m ahead of the base)
        assert 1.4 < s.position[0] < 3.8 and abs(s.position[1]) < 0.45


def test_the_same_person_across_poses_matches_other_clothes_and_heights_do_not(
        studio: PeopleStudio, enrolled: BodyGallery) -> None:
    target = looks("distractor", "target")
    others = {"same clothes, 2 % shorter": looks("distractor", "lookalike"),
              "same clothes, 6 % taller": target.model_copy(update={"height_scale": 1.06}),
              "other clothes, about her height": looks("indoor_route", "passer_by"),
              "similar clothes, 4 % taller": looks("similar_clothes", "lookalike")}
    same = [enrolled.score(describe(one(studio, (target, x, y, yaw), gait=1.0), LOOK)).total for x, y, yaw in POSES]
    assert min(same) >= MATCH.accept_score + 0.05, same
    for name, appearance in others.items():
        scores = [enrolled.score(describe(one(studio, (appearance, x, y, yaw)), LOOK)).total for x, y, yaw in POSES]
        assert max(scores) < MATCH.accept_score - 0.1, (name, scores)
        assert min(same) - max(scores) > 0.2, (name, scores)


def test_two_people_side_by_side_are_two_candidates(studio: PeopleStudio, enrolled: BodyGallery) -> None:
    found = segments(studio, [(looks("distractor", "target"), 2.2, -0.9, 0.0),
                              (looks("group_stop", "bystander_b"), 2.4, 0.0, 0.0)])
    assert len(found) == 2
    scores = sorted(enrolled.score(describe(s, LOOK)).total for s in found)
    assert scores[1] >= MATCH.accept_score and scores[1] - scores[0] > MATCH.margin


def test_furniture_walls_and_pillars_are_not_people(studio: PeopleStudio) -> None:
    assert segments(studio, []) == []   # the hall from the origin: walls, a pillar, boxes, nobody


def test_the_histogram_ignores_brightness(studio: PeopleStudio) -> None:
    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 255, (500, 3)).astype(np.uint8)
    pixels[:250] = (196, 38, 44)
    dimmer = (pixels.astype(np.float32) * 0.6).astype(np.uint8)
    a, b = colour_histogram(pixels, LOOK), colour_histogram(dimmer, LOOK)
    assert float(np.sqrt(a * b).sum()) > 0.9


# ---- the margin rule ---------------------------------------------------------------------------
def _segment(x: float, y: float = 0.0) -> PersonSegment:
    empty = np.zeros((1, 1), bool)
    return PersonSegment(empty, np.zeros(0), np.zeros((0, 3), np.uint8), 1.67, False, 0.45, (x, y), x,
                         (0.0, 0.0, 10.0, 10.0), (0.0, 0.0, 5.0, 5.0))


def _score(total: float) -> BodyScore:
    return BodyScore(total, total, None, None, None)


def test_a_clear_match_is_accepted_after_consecutive_searches() -> None:
    matcher = BodyMatcher(MATCH)
    decisions = [matcher.decide([(_segment(2.0 + 0.1 * i), _score(0.97), False),
                                 (_segment(2.0, 1.0), _score(0.55), False)], 0.5, 0.2 * i) for i in range(3)]
    assert [d.accepted for d in decisions] == [False, False, True]
    assert decisions[-1].margin == pytest.approx(0.97 - 0.55) and "3 matches in a row" in decisions[-1].reason


@pytest.mark.parametrize(("candidates", "risk", "why"), [
    ([(0.95, False), (0.90, False)], 0.0, "another candidate within"),      # two alike in view
    ([(0.95, False)], 0.92, "look-alike risk"),                            # a known look-alike exists
    ([(0.97, True)], 0.0, "a face on it is not the enrolled one"),          # the face overrides the body
    ([(0.80, False)], 0.0, "score below"),
])
def test_a_look_alike_is_refused(candidates: list[tuple[float, bool]], risk: float, why: str) -> None:
    matcher = BodyMatcher(MATCH)
    for step in range(5):
        decision = matcher.decide([(_segment(2.0, i), _score(s), veto) for i, (s, veto) in enumerate(candidates)],
                                  risk, 0.2 * step)
        assert not decision.accepted and why in decision.reason and decision.streak == 0


def test_a_jump_to_another_place_restarts_the_run() -> None:
    matcher = BodyMatcher(MATCH)
    places = [2.0, 2.1, 3.5, 3.6, 3.7]
    accepted = [matcher.decide([(_segment(x), _score(0.97), False)], 0.0, 0.2 * i).accepted
                for i, x in enumerate(places)]
    assert accepted == [False, False, False, False, True]


def test_the_gallery_learns_the_risk_and_round_trips() -> None:
    look = BodyLook(colour_histogram(np.full((100, 3), (196, 38, 44), np.uint8), LOOK),
                    np.zeros(51, np.float32), 1.67, 0.45)
    gallery = BodyGallery(MATCH, LOOK, [look], [look], risk=0.0)
    assert gallery.note_other(_score(0.7)) and not gallery.note_other(_score(0.6)) and gallery.risk == 0.7
    again = BodyGallery.from_arrays(MATCH, LOOK, *gallery.arrays())
    assert len(again) == 2 and again.risk == pytest.approx(0.7)
    assert again.score(look).total == pytest.approx(1.0) and math.isnan(
        BodyLook.from_vector(BodyLook(look.torso, look.legs, math.nan, math.nan).vector()).height_m)
