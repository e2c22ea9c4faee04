"""Target choice and the enrolment state machine (geometry and bookkeeping; embeddings given)."""

from __future__ import annotations

import numpy as np

from services.reid.enrol import Enrolment, EnrolStatus, choose_target, follow_target
from services.reid.faces import Face
from services.reid.settings import ReidSettings

SETTINGS = ReidSettings(enrol_samples=5, enrol_min_samples=3)
SIZE = (640, 480)


def face(x: float, y: float, w: float) -> Face:
    return Face(box=(x, y, w, w * 1.2), landmarks=np.zeros((5, 2), np.float32), score=0.9)


def unit(seed: int) -> np.ndarray:
    vector = np.random.default_rng(seed).normal(size=128).astype(np.float32)
    return vector / np.linalg.norm(vector)


def depth_with(faces_and_depths: list[tuple[Face, float]]) -> np.ndarray:
    depth = np.full((SIZE[1], SIZE[0]), np.nan, np.float32)
    for f, metres in faces_and_depths:
        x, y, w, h = (int(v) for v in f.box)
        depth[y:y + h, x:x + w] = metres
    return depth


def test_the_largest_face_near_the_centre_wins() -> None:
    central, big_corner, small = face(290, 200, 60), face(0, 0, 70), face(400, 220, 30)
    assert choose_target([small, big_corner, central], SIZE, None, SETTINGS) is central


def test_faces_without_valid_depth_in_range_are_not_chosen() -> None:
    near, far = face(290, 200, 60), face(420, 200, 50)
    depth = depth_with([(near, 8.0), (far, 2.0)])  # the central face is beyond max_depth_m
    assert choose_target([near, far], SIZE, depth, SETTINGS) is far
    assert choose_target([near], SIZE, depth_with([]), SETTINGS) is None


def test_an_operator_box_selects_the_face_inside_it() -> None:
    central, left = face(290, 200, 60), face(40, 200, 40)
    assert choose_target([central, left], SIZE, None, SETTINGS, (0, 150, 200, 300)) is left
    assert choose_target([central], SIZE, None, SETTINGS, (0, 150, 200, 300)) is None


def test_follow_target_keeps_the_same_face() -> None:
    previous = face(300, 200, 50)
    moved, other = face(310, 205, 50), face(100, 200, 50)
    assert follow_target([other, moved], previous.box) is moved
    assert follow_target([other], previous.box) is None


def _run(enrolment: Enrolment, script: list[tuple[list[Face], np.ndarray | None]]) -> EnrolStatus:
    status = EnrolStatus.COLLECTING
    for index, (faces, vector) in enumerate(script):
        status = enrolment.update(faces, lambda _f, v=vector: v, SIZE, None, 0.1 * index)
    return status


def test_enrolment_completes_after_enough_samples_and_keeps_diverse_ones() -> None:
    enrolment = Enrolment(SETTINGS, 0.0)
    base = unit(0)
    script = [([face(300 + i, 200, 50)], (base + 0.6 * unit(i + 1)) / np.linalg.norm(base + 0.6 * unit(i + 1)))
              for i in range(5)]
    assert _run(enrolment, script) is EnrolStatus.DONE
    assert enrolment.samples == 5 and 2 <= len(enrolment.members) <= SETTINGS.gallery_size


def test_a_different_person_is_not_mixed_into_the_enrolment() -> None:
    enrolment = Enrolment(SETTINGS, 0.0)
    script = [([face(300, 200, 50)], unit(0)), ([face(302, 200, 50)], unit(99))]  # unrelated
    assert _run(enrolment, script) is EnrolStatus.COLLECTING
    assert enrolment.samples == 1


def test_losing_the_face_after_the_minimum_ends_early() -> None:
    enrolment = Enrolment(SETTINGS, 0.0)
    script = [([face(300, 200, 50)], unit(0))] * 3 + [([], None)] * 7  # gone for 0.7 s
    assert _run(enrolment, script) is EnrolStatus.DONE
    assert enrolment.samples == 3 and "lost" in enrolment.reason


def test_a_timeout_below_the_minimum_fails() -> None:
    enrolment = Enrolment(SETTINGS, 0.0)
    enrolment.update([face(300, 200, 50)], lambda _f: unit(0), SIZE, None, 0.0)
    status = enrolment.update([], lambda _f: unit(0), SIZE, None, SETTINGS.enrol_timeout_s + 1)
    assert status is EnrolStatus.FAILED and "timed out" in enrolment.reason


def test_a_target_lost_before_the_minimum_is_chosen_again() -> None:
    enrolment = Enrolment(SETTINGS, 0.0)
    first = [([face(360, 200, 40)], unit(0))]
    moved_away = [([face(300, 200, 40)], unit(0))] * 7  # 60 px off: not "the same face" any more
    settle = [([face(301, 200, 40)], unit(0))] * 4
    status = _run(enrolment, first + moved_away + settle)
    assert status is EnrolStatus.DONE  # re-chosen at 300 px after 0.5 s, 5 samples there
    assert abs(enrolment.last_face.box[0] - 301) < 1
