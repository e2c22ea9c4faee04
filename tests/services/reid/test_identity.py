"""The identity check at PL 0 (``services.reid.identity``), pure core on scripted faces."""

from __future__ import annotations

from dataclasses import dataclass

from services.reid.identity import IdentityChecker, IdentitySettings, LazyFace, nose_offset

BOX = (100.0, 100.0, 80.0, 160.0)          # the tracked upper body
ON_BOX = (125.0, 70.0, 30.0, 30.0)         # a face at its top (centre 140, 85: above the box top, in reach)
ELSEWHERE = (400.0, 80.0, 30.0, 30.0)


@dataclass(frozen=True)
class ScoredFace:
    """A detected face (x, y, w, h) with its similarity already known (a JudgedFace)."""

    box: tuple[float, float, float, float]
    similarity: float
    nose_offset: float = 0.0


def checker(**update: object) -> IdentityChecker:
    return IdentityChecker(IdentitySettings(**update), match_threshold=0.45)  # type: ignore[arg-type]


def test_her_face_on_the_box_confirms_and_no_face_is_no_verdict() -> None:
    c = checker()
    verdict = c.judge(0, BOX, [ScoredFace(ON_BOX, 0.7)])
    assert verdict is not None and verdict.verdict == "confirmed"
    assert c.judge(0, BOX, []) is None
    assert c.judge(0, BOX, [ScoredFace(ELSEWHERE, 0.1)]) is None   # someone else beside her box: not on it
    assert c.judge(0, BOX, [ScoredFace((125.0, 70.0, 12.0, 12.0), 0.0)]) is None   # too small to judge


def test_another_face_on_the_box_fails_then_the_second_failure_confirms_the_mismatch() -> None:
    c = checker()
    first = c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1)])
    second = c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1)])
    assert first is not None and first.verdict == "failed"
    assert second is not None and second.verdict == "mismatch"
    # a new track starts counting again
    third = c.judge(1, BOX, [ScoredFace(ON_BOX, 0.1)])
    assert third is not None and third.verdict == "failed"


def test_a_confirmation_breaks_the_run_of_failures() -> None:
    c = checker()
    c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1)])
    c.judge(0, BOX, [ScoredFace(ON_BOX, 0.6)])
    again = c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1)])
    assert again is not None and again.verdict == "failed"


def test_her_face_elsewhere_while_the_box_shows_another_is_a_mismatch_at_once() -> None:
    verdict = checker().judge(0, BOX, [ScoredFace(ON_BOX, 0.05), ScoredFace(ELSEWHERE, 0.8)])
    assert verdict is not None and verdict.verdict == "mismatch" and "400" in verdict.detail


def test_a_near_profile_cannot_fail_the_check_but_a_frontal_face_can() -> None:
    # distractor seed 1: her own near-profile scored 0.07-0.19 with the nose 1.2-1.8 eye distances off
    profile = [[383.0, 165.0], [387.0, 165.0], [393.0, 175.0], [384.0, 185.0], [388.0, 185.0]]
    frontal = [[345.0, 160.0], [375.0, 160.0], [359.0, 172.0], [348.0, 185.0], [372.0, 185.0]]
    assert nose_offset(profile) > 1.0 and nose_offset(frontal) < 0.1
    c = checker()
    assert c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1, nose_offset(profile))]) is None
    verdict = c.judge(0, BOX, [ScoredFace(ON_BOX, 0.1, nose_offset(frontal))])
    assert verdict is not None and verdict.verdict == "failed"


def test_her_three_quarter_profile_close_up_cannot_fail_the_check() -> None:
    # indoor_route seed 2 (session 11): at 0.6 m her turned face scored 0.23 with the nose about half an
    # eye distance off the eyes' midpoint (eyes 8 px apart in a 36 px face: a frontal face has 0.45 of its width)
    three_quarter = [[172.0, 201.0], [180.0, 201.0], [179.6, 213.0], [177.0, 227.0], [183.0, 227.0]]
    assert 0.4 < nose_offset(three_quarter) < 0.5
    assert checker().judge(0, BOX, [ScoredFace(ON_BOX, 0.23, nose_offset(three_quarter))]) is None


def test_a_face_between_the_thresholds_is_no_evidence() -> None:
    # her face turned or blurred scores below the match threshold but above the mismatch one
    assert checker().judge(0, BOX, [ScoredFace(ON_BOX, 0.35)]) is None


def test_checks_run_at_the_low_rate_and_faster_while_a_second_face_is_in_view() -> None:
    # times in eighths of a second and periods of 1 and 0.25 s: exact in binary
    c = checker(rate_hz=1.0, crowded_rate_hz=4.0)
    assert [t / 8 for t in range(24) if c.due(t / 8)] == [0.0, 1.0, 2.0]
    c = checker(rate_hz=1.0, crowded_rate_hz=4.0)
    assert c.due(0.0)
    c.judge(0, BOX, [ScoredFace(ON_BOX, 0.7), ScoredFace(ELSEWHERE, 0.1)])   # two faces: crowded
    assert [t / 8 for t in range(1, 9) if c.due(t / 8)] == [0.25, 0.5, 0.75, 1.0]
    c.judge(0, BOX, [ScoredFace(ON_BOX, 0.7)])                                 # alone with her again
    assert [t / 8 for t in range(9, 24) if c.due(t / 8)] == [1.25, 2.25]
    assert not checker(enabled=False).due(0.0)


def test_faces_are_looked_for_in_the_head_band_and_beside_it_only() -> None:
    c = checker(near_widths=0.5, region_margin=0.1)
    # the box 80 wide, 160 tall: 0.5 widths + 0.1 heights to each side, 0.3 + 0.1 heights above the top,
    # down to 0.5 + 0.1 heights below it
    assert c.region(BOX, 640, 480) == (44, 36, 236, 196)
    assert c.judge(0, BOX, [ScoredFace(ON_BOX, 0.7)]) is not None   # the face on the box lies in it
    x0, y0, x1, y1 = c.region(BOX, 640, 480) or (0, 0, 0, 0)
    fx, fy, fw, fh = ON_BOX
    assert x0 <= fx and fx + fw <= x1 and y0 <= fy and fy + fh <= y1
    assert c.region((600.0, 0.0, 80.0, 160.0), 640, 480) == (544, 0, 640, 96)   # clipped to the image
    assert c.region((700.0, 100.0, 80.0, 160.0), 640, 480) is None             # off the image: nothing
    assert checker(whole_frame=True).region(BOX, 640, 480) == (0, 0, 640, 480)


class Counted:
    """A face whose similarity counts how often it was asked for (an SFace run each, in the service)."""

    def __init__(self, box: tuple[float, float, float, float], similarity: float) -> None:
        self.calls = 0
        self.face = LazyFace(box, 0.0, self._score)
        self._value = similarity

    def _score(self) -> float:
        self.calls += 1
        return self._value


def test_only_the_faces_the_verdict_needs_are_embedded() -> None:
    c = checker()
    mine, other = Counted(ON_BOX, 0.7), Counted(ELSEWHERE, 0.1)
    verdict = c.judge(0, BOX, [other.face, mine.face])
    assert verdict is not None and verdict.verdict == "confirmed"
    assert (mine.calls, other.calls) == (1, 0) and not other.face.embedded   # hers on the box decides
    # the face on the box is not hers: now the other one is looked at (is hers elsewhere?), once
    impostor, her = Counted(ON_BOX, 0.05), Counted(ELSEWHERE, 0.8)
    verdict = c.judge(0, BOX, [impostor.face, her.face])
    assert verdict is not None and verdict.verdict == "mismatch"
    assert (impostor.calls, her.calls) == (1, 1)
    assert c.judge(0, BOX, [Counted(ELSEWHERE, 0.8).face]) is None   # nothing on the box: no verdict
