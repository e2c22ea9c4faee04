"""Spatial regularisation of the filter, applied as a small convolution in the Fourier domain.

The penalty ||w f||^2 uses a window w that is small on the target and grows quadratically
(``reg_window_power``) away from it. In the Fourier domain the product w f is a convolution
with w's Fourier coefficients; dropping the coefficients under ``reg_sparsity_threshold`` of
the largest leaves a few taps, so the normal-equation term W^H W f is a convolution with the
(also small) kernel w * w, restricted to each block's band.
"""

from __future__ import annotations

import numpy as np

from .fourier import centred_frequencies
from .layout import FrequencyLayout
from .settings import EcoSettings


def regularisation_filter(support: tuple[float, float], target_size: tuple[float, float],
                          settings: EcoSettings) -> np.ndarray:
    """Real, symmetric Fourier taps of the regularisation window (rows, cols odd).

    ``support`` is the sample support (pixels of the resampled patch), ``target_size`` the
    target (same units). The window is sampled on an odd grid centred at 0 so its Fourier
    series coefficients are real.
    """
    counts = [round(s) | 1 for s in support]  # odd sample counts
    coords = [centred_frequencies(n) * (s / n) for n, s in zip(counts, support)]
    half_target = [0.5 * t for t in target_size]
    rise = settings.reg_window_edge - settings.reg_window_min
    power = settings.reg_window_power
    window = rise * (np.abs(coords[0][:, None] / half_target[0]) ** power
                     + np.abs(coords[1][None, :] / half_target[1]) ** power) + settings.reg_window_min
    coefficients = np.real(np.fft.fft2(np.fft.ifftshift(window))) / window.size
    coefficients[np.abs(coefficients) < settings.reg_sparsity_threshold * np.abs(coefficients).max()] = 0.0
    # the thresholded window must keep its minimum at reg_window_min (stay positive)
    sparse_window = np.real(np.fft.ifft2(coefficients)) * window.size
    coefficients[0, 0] += settings.reg_window_min - sparse_window.min()
    centred = np.fft.fftshift(coefficients)
    rows = np.flatnonzero(np.any(centred != 0, axis=1))
    cols = np.flatnonzero(np.any(centred != 0, axis=0))
    # keep the kernel centred: symmetric extent around the zero frequency
    cy, cx = counts[0] // 2, counts[1] // 2
    ry = max(cy - rows.min(), rows.max() - cy)
    rx = max(cx - cols.min(), cols.max() - cx)
    return centred[cy - ry: cy + ry + 1, cx - rx: cx + rx + 1].copy()


class RegularisationOperator:
    """Applies W^H W to output-grid filters, block by block inside each block's band.

    W is the convolution with the window's taps w; W^H W f is computed as a 'full'
    convolution with w followed by a 'valid' one (exactly the restriction of w * w * f to the
    band), each pass over the few non-zero taps only.
    """

    def __init__(self, taps: np.ndarray, layout: FrequencyLayout) -> None:
        self.taps = taps
        self.layout = layout
        self.energy = float(np.sum(taps**2))
        self.radius = (taps.shape[0] // 2, taps.shape[1] // 2)
        self._nonzero = [(i, j, float(taps[i, j])) for i, j in zip(*np.nonzero(taps))]

    def _apply_block(self, block: np.ndarray) -> np.ndarray:
        """W^H W of one block's half spectrum (ny, nxh, C).

        Only the columns k2 >= -2 rx that the result depends on are rebuilt from Hermitian
        symmetry (f(-k1, -k2) = conj f(k1, k2)); both passes stay on that half.
        """
        ny, nxh, channels = block.shape
        ry, rx = self.radius
        extra = 2 * rx  # negative-frequency columns needed
        padded = np.zeros((ny + 4 * ry, nxh + 2 * extra, channels), dtype=block.dtype)
        mirrored = min(extra, nxh - 1)
        if mirrored:
            padded[2 * ry: 2 * ry + ny, extra - mirrored: extra] = np.conj(block[::-1, mirrored:0:-1])
        padded[2 * ry: 2 * ry + ny, extra: extra + nxh] = block
        grown = np.zeros((ny + 2 * ry, nxh + 2 * rx, channels), dtype=block.dtype)
        for i, j, value in self._nonzero:  # full convolution, columns k2 in [-rx, nxh + rx)
            grown += value * padded[i: i + ny + 2 * ry, j: j + nxh + 2 * rx]
        out = np.zeros_like(block)
        for i, j, value in self._nonzero:  # valid convolution, columns k2 in [0, nxh)
            out += value * grown[i: i + ny, j: j + nxh]
        return out

    def apply(self, filters: np.ndarray) -> np.ndarray:
        """W^H W f for an output-grid filter (Ny, Nxh, C); zero outside each block's band."""
        layout = self.layout
        out = np.zeros_like(filters)
        for b in range(len(layout.block_sizes)):
            rows, cols = layout.band(b)
            out[rows, cols, layout.channel_slices[b]] = self._apply_block(layout.block(filters, b))
        return out
