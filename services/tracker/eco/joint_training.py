"""First-frame joint optimisation of the filter and the projection matrices (Gauss-Newton).

Around the current (f0, P0) the score sum_c f_c (P^T x)_c is linearised in the projection
update dP: (P0^T x) f + (dP^T x) f0. Each Gauss-Newton step solves the resulting linear
least-squares problem in (f, dP), with the spatial regulariser on f and a Tikhonov term
``projection_reg * ||P0 + dP||^2``, by preconditioned CG; then P = P0 + dP.
"""

from __future__ import annotations

import math

import numpy as np

from .cg import conjugate_gradient, weighted_inner
from .filter_training import preconditioner
from .layout import FrequencyLayout
from .projection import project
from .regularisation import RegularisationOperator
from .settings import EcoSettings


def _stack(values: np.ndarray) -> np.ndarray:
    """(K, D) complex -> (2K, D) real: real parts above imaginary parts."""
    return np.concatenate([values.real, values.imag])


def _unstack(values: np.ndarray) -> np.ndarray:
    """Inverse of ``_stack``."""
    half = values.shape[0] // 2
    return values[:half] + 1j * values[half:]


class _Packing:
    """Packs (filter, [dP_b]) into one complex vector for the CG solver."""

    def __init__(self, layout: FrequencyLayout, projections: list[np.ndarray]) -> None:
        self.layout = layout
        self.shapes = [p.shape for p in projections]
        self.filter_size = int(np.prod(layout.shape))
        self.offsets = np.cumsum([self.filter_size] + [int(np.prod(s)) for s in self.shapes])

    def pack(self, filters: np.ndarray, deltas: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([filters.ravel()] + [d.ravel().astype(np.complex128) for d in deltas])

    def unpack(self, vector: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        filters = vector[: self.filter_size].reshape(self.layout.shape)
        deltas = [np.real(vector[self.offsets[i]: self.offsets[i + 1]]).reshape(shape)
                  for i, shape in enumerate(self.shapes)]
        return filters, deltas


def joint_training(x_blocks: list[np.ndarray], projections: list[np.ndarray], layout: FrequencyLayout,
                   reg: RegularisationOperator, label: np.ndarray,
                   settings: EcoSettings) -> tuple[np.ndarray, list[np.ndarray]]:
    """Jointly optimise the filter and projections on the first sample.

    ``x_blocks``: interpolated, unprojected half spectra per block (ny_b, nxh_b, D_b);
    ``projections``: PCA-initialised (D_b, C_b) matrices. Returns (filter, projections).
    """
    projections = [p.copy() for p in projections]
    packing = _Packing(layout, projections)
    filters = np.zeros(layout.shape, dtype=np.complex128)
    reg_p = settings.projection_reg
    band_weights = [layout.weights[layout.band(b)][:, :, None] for b in range(len(x_blocks))]
    # real-stacked copies (real parts over imaginary parts) so the projection products with the
    # real dP are real matrix products: x dP and Re(w conj(x)^T g)
    stacked_x = [_stack(x.reshape(-1, x.shape[2])) for x in x_blocks]
    stacked_wx = [_stack((w * x).reshape(-1, x.shape[2])) for w, x in zip(band_weights, x_blocks)]
    labels = [label[layout.band(b)] for b in range(len(x_blocks))]
    total_dims = sum(x.shape[2] for x in x_blocks)
    proj_diag = [np.full(p.shape, settings.precond_proj_param
                         * (float(np.sum(w[:, :, 0] * np.abs(y) ** 2)) / total_dims + reg_p), dtype=np.complex128)
                 for p, w, y in zip(projections, band_weights, labels)]
    inner_weights = np.concatenate([layout.entry_weights.ravel()]
                                   + [np.ones(int(np.prod(p.shape))) for p in projections])
    inner = weighted_inner(inner_weights)
    iterations = math.ceil(settings.init_cg_iterations / settings.init_gauss_newton_iterations)
    for _ in range(settings.init_gauss_newton_iterations):
        z = layout.assemble([project(x, p) for x, p in zip(x_blocks, projections)])
        conj_z = np.conj(z)
        f0_blocks = [layout.block(filters, b).copy() for b in range(len(x_blocks))]

        def lhs(vector: np.ndarray, z: np.ndarray = z, conj_z: np.ndarray = conj_z,
                f0_blocks: list[np.ndarray] = f0_blocks) -> np.ndarray:
            f, deltas = packing.unpack(vector)
            score = np.sum(z * f, axis=2)
            for b, (sx, delta, f0) in enumerate(zip(stacked_x, deltas, f0_blocks)):
                score[layout.band(b)] += np.sum(f0 * _unstack(sx @ delta).reshape(f0.shape), axis=2)
            out_f = conj_z * score[:, :, None] + reg.apply(f)
            out_p = []
            for b, (swx, delta, f0) in enumerate(zip(stacked_wx, deltas, f0_blocks)):
                back = (np.conj(f0) * score[layout.band(b)][:, :, None]).reshape(-1, f0.shape[2])
                out_p.append(swx.T @ _stack(back) + reg_p * delta)
            return packing.pack(out_f, out_p)

        rhs_f = conj_z * label[:, :, None]
        rhs_p = []
        for swx, f0, y, p in zip(stacked_wx, f0_blocks, labels, projections):
            back = (np.conj(f0) * y[:, :, None]).reshape(-1, f0.shape[2])
            rhs_p.append(swx.T @ _stack(back) - reg_p * p)
        diag_f = preconditioner(np.abs(z) ** 2, layout, reg, settings)
        diag = packing.pack(diag_f, [np.real(d) for d in proj_diag])
        start = packing.pack(filters, [np.zeros_like(p) for p in projections])
        solution, _, _ = conjugate_gradient(lhs, packing.pack(rhs_f, rhs_p), start, diag, inner, iterations,
                                            polak_ribiere=False)
        filters, deltas = packing.unpack(solution)
        filters = filters.copy()
        projections = [p + d for p, d in zip(projections, deltas)]
    return filters, projections
