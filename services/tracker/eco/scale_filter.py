"""fDSST scale filter: a 1-D correlation filter over 17 scales, read out on 33 interpolated ones.

Each scale sample is the target region at one scale, resampled bilinearly (sub-pixel exact) to
a fixed small size and described by fHOG (cell 4), one column per scale. The features are compressed with an
orthonormal basis (QR) of the running-average sample and windowed over the scale axis; the
response is upsampled in the Fourier domain to the interpolated scale grid (33 scales, step
1.02) and its maximum taken there.
"""

from __future__ import annotations

import numpy as np

from .features.fhog import fhog_batch
from .patches import warp_patch
from .settings import EcoSettings


def resize_spectrum(spectrum: np.ndarray, length: int) -> np.ndarray:
    """Zero-pad (or truncate) a 1-D DFT to ``length`` bins, keeping the signal amplitude."""
    n = spectrum.shape[-1]
    out = np.zeros(spectrum.shape[:-1] + (length,), dtype=np.complex128)
    keep = min(n, length)
    positive = (keep + 1) // 2  # bins 0 .. positive-1
    negative = (keep - 1) // 2  # the last ``negative`` bins
    scaling = length / n
    out[..., :positive] = scaling * spectrum[..., :positive]
    if negative:
        out[..., -negative:] = scaling * spectrum[..., -negative:]
    return out


class ScaleFilter:
    """Scale estimation for a target of initial size ``init_target_size`` (h, w pixels)."""

    def __init__(self, settings: EcoSettings, init_target_size: tuple[float, float]) -> None:
        self.settings = settings
        n, n_interp = settings.scale_filter_scales, settings.scale_interp_scales
        half = (n - 1) // 2
        exponents = (np.arange(n) - half) * n_interp / n
        sigma = n_interp * settings.scale_sigma_factor
        shifted = np.roll(exponents, -half)  # zero scale change at index 0
        self.label_f = np.fft.fft(np.exp(-0.5 * shifted**2 / sigma**2))
        self.size_factors = settings.scale_step ** exponents
        interp_half = (n_interp - 1) // 2
        self.interp_exponents = np.roll(np.arange(n_interp) - interp_half, -interp_half).astype(np.float64)
        self.window = np.hanning(n)  # symmetric Hann over the scales (zero at both ends)
        area = float(init_target_size[0] * init_target_size[1])
        factor = np.sqrt(settings.scale_model_max_area / area) if area > settings.scale_model_max_area else 1.0
        min_side = 2 * settings.scale_hog_cell_size
        model_h, model_w = (max(int(np.floor(s * factor)), min_side) for s in init_target_size)
        self.model_size = (model_h, model_w)
        self.numerator_sample: np.ndarray | None = None
        self.basis: np.ndarray | None = None
        self.numerator_f: np.ndarray | None = None
        self.denominator_f: np.ndarray | None = None

    def samples(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
                scale: float) -> np.ndarray:
        """(d, n) fHOG columns of the target region at every filter scale (sub-pixel exact boxes)."""
        patches = np.empty((len(self.size_factors), *self.model_size, image.shape[2] if image.ndim == 3 else 1),
                           np.uint8)
        for k, factor in enumerate(self.size_factors):
            size = (max(base_size[0] * scale * factor, 2.0), max(base_size[1] * scale * factor, 2.0))
            patches[k] = warp_patch(image, centre, size, self.model_size).reshape(patches.shape[1:])
        features = fhog_batch(patches, self.settings.scale_hog_cell_size)
        return features.reshape(len(patches), -1).T.astype(np.float64)

    def _project(self, basis: np.ndarray, sample: np.ndarray) -> np.ndarray:
        return np.fft.fft((basis.T @ sample) * self.window[None, :], axis=1)

    def update(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
               scale: float) -> None:
        """Learn from the target at ``centre`` and the current ``scale``."""
        lr = self.settings.scale_learning_rate
        sample = self.samples(image, centre, base_size, scale)
        numerator, denominator = self.numerator_sample, self.denominator_f
        self.numerator_sample = sample if numerator is None else (1 - lr) * numerator + lr * sample
        self.basis = np.linalg.qr(self.numerator_sample)[0]
        basis_den = np.linalg.qr(sample)[0]
        self.numerator_f = self.label_f[None, :] * np.conj(self._project(self.basis, self.numerator_sample))
        new_den = np.sum(np.abs(self._project(basis_den, sample)) ** 2, axis=0)
        self.denominator_f = new_den if denominator is None else (1 - lr) * denominator + lr * new_den

    def estimate(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
                 scale: float) -> float:
        """Scale change factor of the target at ``centre`` relative to ``scale``."""
        if self.basis is None or self.numerator_f is None or self.denominator_f is None:
            raise RuntimeError("scale filter used before update()")
        sample_f = self._project(self.basis, self.samples(image, centre, base_size, scale))
        response_f = np.sum(self.numerator_f * sample_f, axis=0) / (self.denominator_f + self.settings.scale_lambda)
        response = np.real(np.fft.ifft(resize_spectrum(response_f, len(self.interp_exponents))))
        # the maximum on the interpolated grid; no sub-step refinement: a parabola through
        # noisy neighbours lets the scale creep every frame (measured: lower OTB success)
        best = int(np.argmax(response))
        return float(self.settings.scale_step ** self.interp_exponents[best])
