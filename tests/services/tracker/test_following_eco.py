"""The real ECO-HC core behind Following on synthetic frames: no learn() while PL >= 1."""

from __future__ import annotations

import numpy as np

from lab.tracker.longterm import iou
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.eco import EcoSettings, EcoTracker
from services.tracker.following import Following, FollowingSettings
from tests.services.tracker.synthetic import scene, target_box

POLE = (150, 240)
"""Grey occluder columns: the 40 px wide target is fully hidden while 150 <= x <= 200."""
FRAMES = 75


class SpyTracker:
    """Forwards to a real EcoTracker and records the PL at every learn() call."""

    def __init__(self, following_ref: list[Following]) -> None:
        self._inner = EcoTracker(EcoSettings())
        self._following = following_ref
        self.learn_pls: list[int] = []

    def initialize(self, image, box) -> None:
        self._inner.initialize(image, box)

    def track(self, image, estimate_scale: bool = True):
        return self._inner.track(image, estimate_scale)

    def learn(self) -> None:
        self.learn_pls.append(self._following[0].pl)
        self._inner.learn()


def run(high_confidence_update: bool) -> tuple[list, list[SpyTracker]]:
    spies: list[SpyTracker] = []
    ref: list[Following] = []

    def make() -> SpyTracker:
        spies.append(SpyTracker(ref))
        return spies[-1]

    settings = FollowingSettings(credibility=CredibilitySettings(),
                                 high_confidence_update=high_confidence_update)
    following = Following(settings, make)
    ref.append(following)
    following.start(scene(0, POLE), target_box(0))
    verdicts = [following.step(scene(i, POLE), stamp_s=i / 30.0) for i in range(1, FRAMES)]
    return verdicts, spies


def test_no_learning_while_not_credible_with_real_eco() -> None:
    verdicts, spies = run(high_confidence_update=True)
    pls = [v.assessment.pl for v in verdicts]
    hidden = [i for i in range(1, FRAMES) if POLE[0] <= target_box(i)[0] <= POLE[1] - 40]
    assert any(pls[i - 1] >= 1 for i in hidden), f"PL never left 0 behind the pole: {pls}"
    assert spies[0].learn_pls, "the tracker never learned"
    assert all(pl == 0 for pl in spies[0].learn_pls)
    assert all(v.learned == (v.assessment.pl == 0 and not v.assessment.low) for v in verdicts)
    # before the pole the box is on the target
    assert np.mean([iou(v.box, target_box(i + 1)) for i, v in enumerate(verdicts[:30])]) > 0.6


def test_learning_goes_on_when_high_confidence_update_is_off() -> None:
    _, spies = run(high_confidence_update=False)
    assert len(spies[0].learn_pls) == FRAMES - 1
    assert any(pl >= 1 for pl in spies[0].learn_pls)
