"""The tracker on synthetic sequences: translation, scale, determinism, learn() gating."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.tracker.eco import EcoSettings, EcoTracker, TrackResult

HEIGHT, WIDTH = 240, 320


def textures(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    background = cv2.GaussianBlur(rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8), (0, 0), 3)
    background = cv2.normalize(background, None, 40, 200, cv2.NORM_MINMAX)
    target = rng.integers(0, 256, (12, 12, 3), dtype=np.uint8)
    target = cv2.resize(target, (48, 48), interpolation=cv2.INTER_NEAREST)  # blocky, colourful texture
    return background, target


def render(background: np.ndarray, target: np.ndarray, centre: tuple[float, float], scale: float = 1.0) -> np.ndarray:
    """Frame with ``target`` scaled by ``scale`` and centred at (x, y), sub-pixel exact."""
    h, w = target.shape[:2]
    matrix = np.array([[scale, 0.0, centre[0] - scale * w / 2.0], [0.0, scale, centre[1] - scale * h / 2.0]])
    warped = cv2.warpAffine(target, matrix, (WIDTH, HEIGHT), flags=cv2.INTER_LINEAR)
    mask = cv2.warpAffine(np.ones((h, w), np.float32), matrix, (WIDTH, HEIGHT), flags=cv2.INTER_LINEAR)[:, :, None]
    return (background * (1 - mask) + warped * mask).astype(np.uint8)


def path(frame: int) -> tuple[float, float]:
    return (160 + 60 * np.sin(2 * np.pi * frame / 100), 120 + 40 * np.sin(2 * np.pi * frame / 70))


def run(frames: list[np.ndarray], box: tuple[float, float, float, float], learn: bool = True,
        settings: EcoSettings | None = None) -> list[TrackResult]:
    tracker = EcoTracker(settings or EcoSettings())
    tracker.initialize(frames[0], box)
    results = []
    for frame in frames[1:]:
        results.append(tracker.track(frame))
        if learn:
            tracker.learn()
    return results


@pytest.fixture(scope="module")
def moving_sequence() -> tuple[list[np.ndarray], list[tuple[float, float]]]:
    background, target = textures()
    centres = [path(i) for i in range(101)]
    return [render(background, target, c) for c in centres], centres


def test_follows_moving_patch_within_2px(moving_sequence) -> None:
    frames, centres = moving_sequence
    cx, cy = centres[0]
    results = run(frames, (cx - 24, cy - 24, 48, 48))
    errors = [np.hypot(r.peak_xy[0] - c[0], r.peak_xy[1] - c[1]) for r, c in zip(results, centres[1:])]
    assert len(errors) == 100
    assert max(errors) <= 2.0, f"max error {max(errors):.2f} px"
    for r, c in zip(results, centres[1:]):
        x, y, w, h = r.box
        assert abs(x + w / 2 - c[0]) <= 2.0 and abs(y + h / 2 - c[1]) <= 2.0


def test_response_grid_is_centred_and_documented(moving_sequence) -> None:
    frames, centres = moving_sequence
    cx, cy = centres[0]
    tracker = EcoTracker(EcoSettings())
    tracker.initialize(frames[0], (cx - 24, cy - 24, 48, 48))
    result = tracker.track(frames[0])  # same frame: zero displacement
    ny, nx = result.response.shape
    assert result.response.dtype == np.float32 and ny % 2 == 1 and nx % 2 == 1
    peak = np.unravel_index(int(np.argmax(result.response)), result.response.shape)
    assert peak == (ny // 2, nx // 2)
    assert result.response_cell_px > 0
    assert result.peak_value == pytest.approx(float(result.response.max()), rel=0.05)
    assert abs(result.peak_xy[0] - cx) < 0.5 and abs(result.peak_xy[1] - cy) < 0.5


def test_estimates_scale_change_of_1_3_within_5_percent() -> None:
    background, target = textures(1)
    centre = (160.0, 120.0)
    scales = [1.0 + 0.3 * min(i / 60.0, 1.0) for i in range(81)]
    frames = [render(background, target, (centre[0] + 10 * np.sin(i / 9), centre[1]), s)
              for i, s in enumerate(scales)]
    results = run(frames, (centre[0] - 24, centre[1] - 24, 48, 48))
    estimated = results[-1].scale
    assert abs(estimated / 1.3 - 1.0) < 0.05, f"estimated scale {estimated:.3f}"
    assert abs(results[-1].box[2] / (48 * 1.3) - 1.0) < 0.05


def test_scale_is_held_when_estimation_is_off() -> None:
    """While the target is hidden the caller freezes the size; the scale filter is not consulted."""
    background, target = textures(1)
    centre = (160.0, 120.0)
    frames = [render(background, target, centre, 1.0 + 0.3 * min(i / 60.0, 1.0)) for i in range(81)]
    tracker = EcoTracker(EcoSettings())
    tracker.initialize(frames[0], (centre[0] - 24, centre[1] - 24, 48, 48))
    for frame in frames[1:]:
        result = tracker.track(frame, estimate_scale=False)
        tracker.learn()
    assert result.scale == 1.0 and result.box[2] == pytest.approx(48.0)


def test_deterministic(moving_sequence) -> None:
    frames, centres = moving_sequence
    cx, cy = centres[0]
    box = (cx - 24, cy - 24, 48, 48)
    first = run(frames[:40], box)
    second = run(frames[:40], box)
    assert [r.box for r in first] == [r.box for r in second]
    np.testing.assert_array_equal(first[-1].response, second[-1].response)


def test_model_unchanged_without_learn(moving_sequence) -> None:
    frames, centres = moving_sequence
    cx, cy = centres[0]
    tracker = EcoTracker(EcoSettings())
    tracker.initialize(frames[0], (cx - 24, cy - 24, 48, 48))
    for frame in frames[1:8]:
        tracker.track(frame)
        tracker.learn()
    filters = tracker.filters.copy()
    samples, weights, gram = tracker.space.samples.copy(), tracker.space.weights.copy(), tracker.space.gram.copy()
    scale_num = tracker.scale_filter.numerator_f.copy()
    scale_den = tracker.scale_filter.denominator_f.copy()
    for frame in frames[8:30]:
        tracker.track(frame)
    np.testing.assert_array_equal(tracker.filters, filters)
    np.testing.assert_array_equal(tracker.space.samples, samples)
    np.testing.assert_array_equal(tracker.space.weights, weights)
    np.testing.assert_array_equal(tracker.space.gram, gram)
    np.testing.assert_array_equal(tracker.scale_filter.numerator_f, scale_num)
    np.testing.assert_array_equal(tracker.scale_filter.denominator_f, scale_den)
    # learning then changes the model, and a second learn() for the same frame is a no-op
    assert tracker.learn() in (True, False)
    assert not np.array_equal(tracker.space.weights, weights)
    assert tracker.learn() is False


def test_grey_frames_and_bad_input() -> None:
    background, target = textures(2)
    frames = [cv2.cvtColor(render(background, target, path(i)), cv2.COLOR_RGB2GRAY) for i in range(30)]
    cx, cy = path(0)
    results = run(frames, (cx - 24, cy - 24, 48, 48))
    last = path(29)
    assert np.hypot(results[-1].peak_xy[0] - last[0], results[-1].peak_xy[1] - last[1]) < 3.0
    tracker = EcoTracker(EcoSettings())
    with pytest.raises(RuntimeError):
        tracker.track(frames[0])
    with pytest.raises(ValueError):
        tracker.initialize(frames[0], (10, 10, 0, 20))
    with pytest.raises(ValueError):
        tracker.initialize(frames[0].astype(np.float32), (10, 10, 20, 20))


def test_scale_samples_reused_only_when_identical(monkeypatch) -> None:
    """Learning reuses the scale samples of this frame's estimate; the boxes are those of recomputing."""
    from services.tracker.eco import scale_filter

    background, target = textures(1)
    frames = [render(background, target, (160.0 + 10 * np.sin(i / 9), 120.0), 1.0 + 0.3 * min(i / 30.0, 1.0))
              for i in range(41)]
    box = (136.0, 96.0, 48.0, 48.0)
    computed = []
    original = scale_filter.ScaleFilter.samples
    original_once = scale_filter.ScaleFilter._samples_once

    def counting(self, *args):
        computed.append(1)
        return original(self, *args)

    monkeypatch.setattr(scale_filter.ScaleFilter, "samples", counting)
    # the maximum alone leaves the scale unchanged on most frames (the parabola moves it a little on
    # nearly every one): the reuse is exercised without it, and checked exact with it
    settings = [EcoSettings(scale_parabolic_refinement=False), EcoSettings()]
    reused = [[r.box for r in run(frames, box, settings=s)] for s in settings]
    calls_with_reuse = len(computed)
    monkeypatch.setattr(scale_filter.ScaleFilter, "_samples_once",
                        lambda self, image, centre, base, scale, reuse: self.samples(image, centre, base, scale))
    computed.clear()
    assert [[r.box for r in run(frames, box, settings=s)] for s in settings] == reused
    assert len(computed) == 2 * (1 + 2 * 40) > calls_with_reuse  # fewer extractions, same result

    monkeypatch.setattr(scale_filter.ScaleFilter, "_samples_once", original_once)
    tracker = EcoTracker(EcoSettings())
    tracker.initialize(frames[0], box)
    frame = frames[1].copy()
    tracker.track(frame)  # estimate keeps its samples; the frame is not learned
    frame[:] = frames[5]  # the caller reuses its buffer for the next frame
    tracker.track(frame, estimate_scale=False)
    computed.clear()
    tracker.learn()
    assert len(computed) == 1  # a kept sample of an earlier frame is never reused


def test_scale_options_still_estimate_a_1_3_change() -> None:
    """The scale options together (parabola, the off area pre-filter, a smaller model): same 1.3x within 5 %."""
    background, target = textures(1)
    scales = [1.0 + 0.3 * min(i / 60.0, 1.0) for i in range(81)]
    frames = [render(background, target, (160.0 + 10 * np.sin(i / 9), 120.0), s) for i, s in enumerate(scales)]
    settings = EcoSettings(scale_parabolic_refinement=True, scale_area_prefilter=True, scale_model_max_area=256.0)
    tracker = EcoTracker(settings)
    tracker.initialize(frames[0], (136.0, 96.0, 48.0, 48.0))
    for frame in frames[1:]:
        result = tracker.track(frame)
        tracker.learn()
    assert abs(result.scale / 1.3 - 1.0) < 0.05, f"estimated scale {result.scale:.3f}"
