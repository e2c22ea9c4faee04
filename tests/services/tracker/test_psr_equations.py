"""Eqs. (1)-(3) of the paper (PSR, adaptive weights, PSR_Aver) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from services.tracker.credibility import Credibility
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.psr import aver_weights, psr, update_psr_aver


# --- eq. (1) ------------------------------------------------------------------------------------
def test_psr_single_peak_hand_computed() -> None:
    # mean 1, population std sqrt(3): (4 - 1) / sqrt(3) = sqrt(3)
    assert psr(np.array([[0.0, 0.0], [0.0, 4.0]], dtype=np.float32)) == pytest.approx(math.sqrt(3.0))


def test_psr_ramp_hand_computed() -> None:
    # mean 3, population std sqrt(2): (5 - 3) / sqrt(2)
    assert psr(np.arange(1.0, 6.0)) == pytest.approx(2.0 / math.sqrt(2.0))


def test_psr_is_invariant_to_offset_and_gain() -> None:
    rng = np.random.default_rng(3)
    response = rng.normal(size=(50, 50)).astype(np.float32)
    assert psr(response * 7.0 + 100.0) == pytest.approx(psr(response), rel=1e-5)


def test_psr_sharp_peak_beats_flat_noise() -> None:
    rng = np.random.default_rng(4)
    noise = rng.normal(scale=0.1, size=(64, 64))
    peaked = noise.copy()
    peaked[32, 32] = 5.0
    assert psr(peaked) > 3 * psr(noise)


def test_psr_degenerate_maps_are_zero() -> None:
    assert psr(np.ones((10, 10))) == 0.0
    assert psr(np.array([1.0, np.nan, 3.0])) == 0.0
    assert psr(np.array([1.0, np.inf])) == 0.0
    assert psr(np.zeros((0,))) == 0.0


# --- eq. (3) ------------------------------------------------------------------------------------
def test_weights_inside_band_hand_computed() -> None:
    # 0.9 + 0.09/0.4 * |10-8|/10 = 0.9 + 0.225*0.2 = 0.945
    w1, w2 = aver_weights(10.0, 8.0, 0.6)
    assert w1 == pytest.approx(0.945)
    assert w2 == pytest.approx(0.055)


def test_weights_span_exactly_the_band() -> None:
    assert aver_weights(10.0, 10.0, 0.6) == pytest.approx((0.9, 0.1))
    assert aver_weights(10.0, 6.0, 0.6)[0] == pytest.approx(0.99)  # PSR = PSR_Aver*w_min


def test_weights_clamped_when_psr_far_above_average() -> None:
    # unclamped: 0.9 + 0.225*1.0 = 1.125 -> 0.99
    w1, w2 = aver_weights(10.0, 20.0, 0.6)
    assert w1 == pytest.approx(0.99)
    assert w2 == pytest.approx(0.01)
    # unclamped 0.9 + 0.225 * 0.3 = 0.9675 (above the average, still inside)
    assert aver_weights(10.0, 13.0, 0.6)[0] == pytest.approx(0.9675)


# --- eq. (2) ------------------------------------------------------------------------------------
def test_warmup_is_plain_running_mean_of_first_n() -> None:
    settings = CredibilitySettings(warmup_frames=10, w_min=0.6)
    values = [2.0 * k for k in range(1, 11)]
    aver = 0.0
    for n_seen, value in enumerate(values):
        aver = update_psr_aver(aver, value, n_seen, settings)
        assert aver == pytest.approx(np.mean(values[: n_seen + 1]))
    assert aver == pytest.approx(11.0)
    # frame 11 is past the warm-up: a value far below the average leaves it unchanged ...
    assert update_psr_aver(aver, 1.0, 10, settings) == pytest.approx(11.0)
    # ... whereas the running mean would have moved it to (110 + 1)/11
    assert (aver * 10 + 1.0) / 11 != pytest.approx(11.0)


def test_adaptive_update_hand_computed() -> None:
    settings = CredibilitySettings(warmup_frames=10, w_min=0.6)
    assert update_psr_aver(10.0, 8.0, 10, settings) == pytest.approx(10 * 0.945 + 8 * 0.055)  # 9.89
    assert update_psr_aver(10.0, 6.0, 10, settings) == pytest.approx(9.96)   # boundary: >= updates
    assert update_psr_aver(10.0, 5.9, 10, settings) == pytest.approx(10.0)   # below: unchanged
    assert update_psr_aver(10.0, 20.0, 10, settings) == pytest.approx(10.1)  # clamped w1 = 0.99


def test_credibility_feeds_eq2_frame_by_frame() -> None:
    cred = Credibility(CredibilitySettings(warmup_frames=2, w_min=0.6))
    cred.update(8.0, None, 0.0)
    assert cred.update(12.0, None, 0.1).psr_aver == pytest.approx(10.0)
    assert cred.update(8.0, None, 0.2).psr_aver == pytest.approx(9.89)


def test_settings_are_frozen_and_ordered() -> None:
    with pytest.raises(ValidationError):
        CredibilitySettings(w_min=0.8, w_max=0.7)
    with pytest.raises(ValidationError):
        CredibilitySettings(unknown=1)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        CredibilitySettings().k_low = 4  # type: ignore[misc]
