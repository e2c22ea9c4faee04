"""Conjugate gradient, projection and regularisation."""

from __future__ import annotations

import numpy as np

from services.tracker.eco.cg import conjugate_gradient, weighted_inner
from services.tracker.eco.layout import FrequencyLayout
from services.tracker.eco.projection import pca_projection, project
from services.tracker.eco.regularisation import (
    RegularisationOperator,
    regularisation_filter,
)
from services.tracker.eco.settings import EcoSettings


def hermitian_system(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    basis = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    matrix = basis @ basis.conj().T / n + 0.5 * np.eye(n)
    rhs = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    return matrix, rhs


def test_cg_matches_direct_solve_both_formulas() -> None:
    matrix, rhs = hermitian_system(12, 0)
    exact = np.linalg.solve(matrix, rhs)
    inner = weighted_inner(np.ones(12))
    diag = np.real(np.diag(matrix))
    for polak_ribiere in (True, False):
        solution, state, norms = conjugate_gradient(lambda v: matrix @ v, rhs, np.zeros(12, complex), diag, inner,
                                                    40, polak_ribiere=polak_ribiere)
        np.testing.assert_allclose(solution, exact, atol=1e-8)
        assert state is not None and norms[0] > norms[-1]


def test_cg_warm_start_continues_converging() -> None:
    matrix, rhs = hermitian_system(30, 1)
    exact = np.linalg.solve(matrix, rhs)
    inner = weighted_inner(np.ones(30))
    diag = np.ones(30)
    x, state, _ = conjugate_gradient(lambda v: matrix @ v, rhs, np.zeros(30, complex), diag, inner, 5)
    errors = [np.linalg.norm(x - exact)]
    for _ in range(4):
        x, state, _ = conjugate_gradient(lambda v: matrix @ v, rhs, x, diag, inner, 5, state=state, forget_factor=0.7)
        errors.append(np.linalg.norm(x - exact))
    assert errors[-1] < 1e-3 * errors[0]


def test_pca_projection_orthonormal_and_dominant() -> None:
    rng = np.random.default_rng(2)
    direction = np.array([3.0, 1.0, 0.0, 2.0])
    direction /= np.linalg.norm(direction)
    features = rng.standard_normal((20, 20, 1)) * 5 * direction + 0.1 * rng.standard_normal((20, 20, 4))
    basis = pca_projection(features.astype(np.float32), 2)
    assert basis.shape == (4, 2)
    np.testing.assert_allclose(basis.T @ basis, np.eye(2), atol=1e-10)
    assert abs(basis[:, 0] @ direction) > 0.99
    assert project(features, basis).shape == (20, 20, 2)
    np.testing.assert_array_equal(pca_projection(features.astype(np.float32), 2), basis)  # deterministic


def test_regularisation_operator_self_adjoint_positive_and_band_limited() -> None:
    settings = EcoSettings()
    layout = FrequencyLayout([(11, 11), (17, 17)], [4, 2])
    taps = regularisation_filter((66.0, 66.0), (16.0, 12.0), settings)
    assert taps.shape[0] % 2 == 1 and taps.shape[1] % 2 == 1
    np.testing.assert_allclose(taps, taps[::-1, ::-1])
    reg = RegularisationOperator(taps, layout)
    rng = np.random.default_rng(3)
    a = (rng.standard_normal(layout.shape) + 1j * rng.standard_normal(layout.shape)) * layout.mask
    b = (rng.standard_normal(layout.shape) + 1j * rng.standard_normal(layout.shape)) * layout.mask
    # Hermitian-consistent column k2 = 0 so the half spectrum describes a real filter
    for v in (a, b):
        v[:, 0] = 0.5 * (v[:, 0] + np.conj(v[::-1, 0]))
    ra, rb = reg.apply(a), reg.apply(b)
    assert np.all(ra[~layout.mask] == 0)
    assert abs(layout.inner(ra, b) - layout.inner(a, rb)) < 1e-12
    assert layout.inner(ra, a) > 0


def test_regularisation_matches_dense_convolution() -> None:
    """W^H W f equals the masked 'same' convolution of the Hermitian-extended f with w * w."""
    from scipy.signal import convolve2d

    layout = FrequencyLayout([(13, 13), (19, 19)], [3, 2])
    taps = regularisation_filter((78.0, 78.0), (20.0, 14.0), EcoSettings())
    reg = RegularisationOperator(taps, layout)
    rng = np.random.default_rng(4)
    f = (rng.standard_normal(layout.shape) + 1j * rng.standard_normal(layout.shape)) * layout.mask
    full = np.concatenate([np.conj(f[::-1, :0:-1]), f], axis=1)
    kernel = convolve2d(taps, taps)
    expected = np.stack([convolve2d(full[:, :, c], kernel, mode="same") for c in range(full.shape[2])], axis=2)
    expected = expected[:, (layout.nx - 1) // 2:] * layout.mask
    np.testing.assert_allclose(reg.apply(f), expected, atol=1e-14)
