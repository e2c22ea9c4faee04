"""Continuous-domain Fourier maths against direct evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from services.tracker.eco.fourier import (
    bicubic_fourier,
    bicubic_kernel,
    centred_frequencies,
    gaussian_label,
    half_spectrum,
    interpolation_coefficients,
    shift_phase,
    spatial_response,
)

A = -0.75


def test_bicubic_kernel_interpolates() -> None:
    assert bicubic_kernel(np.array([0.0]), A)[0] == 1.0
    np.testing.assert_allclose(bicubic_kernel(np.array([-2.0, -1.0, 1.0, 2.0, 2.5]), A), 0.0, atol=1e-12)


@pytest.mark.parametrize("freq", [0.0, 0.013, 0.1, 0.25, 0.49, 0.8])
def test_bicubic_fourier_matches_numerical_integral(freq: float) -> None:
    x = np.linspace(-2.0, 2.0, 400001)
    integrand = bicubic_kernel(x, A) * np.exp(-2j * np.pi * freq * x)
    numerical = np.trapezoid(integrand, x)
    assert abs(numerical.imag) < 1e-9
    np.testing.assert_allclose(bicubic_fourier(np.array([freq]), A)[0], numerical.real, atol=1e-8)


def test_interpolation_coefficients_match_direct_fourier_series() -> None:
    """Fourier series of the interpolated 2-D signal, computed by dense sampling, vs the formula."""
    rng = np.random.default_rng(0)
    ny, nx, period = 7, 9, 1.0
    x = rng.standard_normal((ny, nx, 1))
    dense = 504  # samples per period on each axis
    t = np.arange(dense) / dense * period

    def axis_weights(n: int) -> np.ndarray:
        centres = (np.arange(n) - (n - 1) / 2) * period / n
        diff = t[:, None] - centres[None, :]
        weights = np.zeros_like(diff)
        for wrap in (-2, -1, 0, 1, 2):  # periodic kernel
            weights += bicubic_kernel((diff + wrap * period) * n / period, A)
        return weights  # (dense, n)

    signal = axis_weights(ny) @ x[:, :, 0] @ axis_weights(nx).T  # J(t1, t2) on the dense grid
    series = np.fft.fft2(signal) / dense**2  # Fourier series coefficients (rectangle rule, exact here)
    k1, k2 = centred_frequencies(ny), np.arange((nx + 1) // 2)
    direct = series[np.ix_(k1 % dense, k2)]
    formula = (half_spectrum(x) * interpolation_coefficients(ny, nx, A)[:, :, None])[:, :, 0]
    np.testing.assert_allclose(formula, direct, atol=1e-6 * np.abs(direct).max())


def test_spatial_response_and_shift_phase() -> None:
    rng = np.random.default_rng(1)
    ny = nx = 9
    spectrum = half_spectrum(rng.standard_normal((ny, nx, 1)))[:, :, 0] / (ny * nx)
    response = spatial_response(spectrum, ny, nx)
    k1, k2 = centred_frequencies(ny), np.arange((nx + 1) // 2)
    weights = np.where(k2 == 0, 1.0, 2.0)
    for m1, m2 in [(0, 0), (3, 1), (8, 5)]:
        phase = np.exp(2j * np.pi * (k1[:, None] * m1 / ny + k2[None, :] * m2 / nx))
        assert response[m1, m2] == pytest.approx(np.real(np.sum(weights * spectrum * phase)), abs=1e-10)
    # a phase shift by whole grid cells rolls the sampled signal
    shifted = spatial_response(spectrum * shift_phase(ny, nx, (2 / ny, -3 / nx)), ny, nx)
    np.testing.assert_allclose(shifted, np.roll(response, (-2, 3), axis=(0, 1)), atol=1e-10)


def test_gaussian_label_is_centred_gaussian() -> None:
    n, support, sigma = 31, 120.0, 6.0
    label = gaussian_label(n, n, (sigma, sigma), (support, support))
    sampled = np.fft.fftshift(spatial_response(label, n, n))
    pixels = (np.arange(n) - n // 2) * support / n
    expected = np.exp(-0.5 * (pixels[:, None] ** 2 + pixels[None, :] ** 2) / sigma**2)
    np.testing.assert_allclose(sampled, expected, atol=1e-4)  # band limit: |k| <= 15
