"""The translation filter's own scale check (``scale_check_every``): follows a size change, gating."""

from __future__ import annotations

import numpy as np
import pytest

from services.tracker.eco import EcoSettings, EcoTracker

from .test_tracker import render, run, textures

CENTRE = (160.0, 120.0)


@pytest.fixture(scope="module")
def growing() -> list[np.ndarray]:
    """41 frames of a textured square growing 1.0 -> 1.25 over 30 frames, swaying sideways."""
    background, target = textures(1)
    scales = [1.0 + 0.25 * min(i / 30.0, 1.0) for i in range(41)]
    return [render(background, target, (CENTRE[0] + 10 * np.sin(i / 9), CENTRE[1]), s) for i, s in enumerate(scales)]


def box() -> tuple[float, float, float, float]:
    return (CENTRE[0] - 24, CENTRE[1] - 24, 48, 48)


def test_the_check_alone_follows_most_of_a_1_25_growth(growing) -> None:
    """Checked every frame with the scale filter skipped there, only the check can change the size.

    It moves only when a sample 2 % larger scores strictly higher, so it lags a steady growth
    (1.195 of 1.3 after 80 frames when measured); without it the size would stay 1.0.
    """
    settings = EcoSettings(scale_check_every=1, scale_check_filter=False)
    results = run(growing, box(), settings=settings)
    assert 1.12 < results[-1].scale < 1.3, f"scale {results[-1].scale:.3f}"
    ratios = np.array([r.scale for r in results]) / np.array([1.0] + [r.scale for r in results[:-1]])
    steps = np.round(np.log(ratios) / np.log(1.02), 6)
    assert set(steps.tolist()) <= {-1.0, 0.0, 1.0}, "a check changes the size by one step or not at all"
    assert np.sum(steps == 1.0) >= 6

def count_estimates(tracker: EcoTracker) -> list[int]:
    calls = [0]
    inner = tracker.scale_filter.estimate

    def counted(*args: object, **kwargs: object) -> float:
        calls[0] += 1
        return inner(*args, **kwargs)  # type: ignore[arg-type]

    tracker.scale_filter.estimate = counted  # type: ignore[method-assign]
    return calls


@pytest.mark.parametrize("check_filter", [True, False])
def test_the_scale_filter_skips_only_check_frames_when_told(growing, check_filter: bool) -> None:
    tracker = EcoTracker(EcoSettings(scale_check_every=3, scale_check_filter=check_filter))
    tracker.initialize(growing[0], box())
    calls = count_estimates(tracker)
    frames = growing[1:31]
    for frame in frames:
        tracker.track(frame)
        tracker.learn()
    checks = len(frames) // 3
    if check_filter:
        assert len(frames) - checks <= calls[0] <= len(frames)  # skipped only when a scaled sample won
    else:
        assert calls[0] == len(frames) - checks


def test_no_check_while_scale_estimation_is_off(growing) -> None:
    tracker = EcoTracker(EcoSettings(scale_check_every=1, scale_check_filter=False))
    tracker.initialize(growing[0], box())
    for frame in growing[1:]:
        result = tracker.track(frame, estimate_scale=False)
        tracker.learn()
    assert result.scale == 1.0


def test_off_by_default_and_off_is_the_plain_tracker(growing) -> None:
    assert EcoSettings().scale_check_every == 0
    plain = run(growing[:30], box())
    never = run(growing[:30], box(), settings=EcoSettings(scale_check_every=1000))
    assert [r.box for r in plain] == [r.box for r in never]
