"""fDSST scale filter: a 1-D correlation filter over 17 scales, read out on 33 interpolated ones.

Each scale sample is the target region at one scale, resampled bilinearly (sub-pixel exact) to
a fixed small size and described by fHOG (cell 4), one column per scale. The features are compressed with an
orthonormal basis (QR) of the running-average sample and windowed over the scale axis; the
response is upsampled in the Fourier domain to the interpolated scale grid (33 scales, step
1.02), its maximum taken there and refined by a parabola through the two neighbours.
"""

from __future__ import annotations

import cv2
import numpy as np

from .features.fhog import fhog_batch
from .patches import crop_replicate, crop_window, warp_patch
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
        # the samples of the last ``estimate``: ``update`` on the same frame at an unchanged
        # scale and position (most frames) needs exactly these again
        self._last: tuple[np.ndarray, tuple, tuple, float, np.ndarray] | None = None

    def new_frame(self) -> None:
        """Forget the samples kept from the last ``estimate`` (a new frame has come)."""
        self._last = None

    def _samples_once(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
                      scale: float, reuse: bool) -> np.ndarray:
        """``samples``; ``update`` reuses those of this frame's ``estimate`` when the arguments match."""
        last, self._last = self._last, None
        if (reuse and last is not None and last[0] is image and last[1] == tuple(centre)
                and last[2] == tuple(base_size) and last[3] == scale):
            return last[4]
        sample = self.samples(image, centre, base_size, scale)
        if not reuse:
            self._last = (image, tuple(centre), tuple(base_size), scale, sample)
        return sample

    def samples(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
                scale: float) -> np.ndarray:
        """(d, n) fHOG columns of the target region at every filter scale (sub-pixel exact boxes)."""
        patches = np.empty((len(self.size_factors), *self.model_size, image.shape[2] if image.ndim == 3 else 1),
                           np.uint8)
        if self.settings.scale_area_prefilter:
            image, centre, base_size = self._shrunk_region(image, centre, base_size, scale)
        for k, factor in enumerate(self.size_factors):
            size = (max(base_size[0] * scale * factor, 2.0), max(base_size[1] * scale * factor, 2.0))
            patches[k] = warp_patch(image, centre, size, self.model_size).reshape(patches.shape[1:])
        features = fhog_batch(patches, self.settings.scale_hog_cell_size)
        return features.reshape(len(patches), -1).T.astype(np.float64)

    def _shrunk_region(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
                       scale: float) -> tuple[np.ndarray, tuple[float, float], tuple[float, float]]:
        """The region of every scale sample, area-averaged so the target at ``scale`` is model-sized.

        The bilinear warps then shrink by at most the scale factors themselves (1.02^8): warping
        a large box straight to the small model size would skip pixels (aliasing).
        """
        size = (base_size[0] * scale, base_size[1] * scale)
        shrink = (self.model_size[0] / size[0], self.model_size[1] / size[1])
        if shrink[0] >= 1.0 and shrink[1] >= 1.0:
            return image, centre, base_size
        reach = float(self.size_factors.max()) + 0.1
        top, left, height, width = crop_window(centre, (size[0] * reach + 4, size[1] * reach + 4))
        region = crop_replicate(image, top, left, height, width)
        out_h = max(round(height * min(shrink[0], 1.0)), 1)
        out_w = max(round(width * min(shrink[1], 1.0)), 1)
        region = cv2.resize(region, (out_w, out_h), interpolation=cv2.INTER_AREA)
        fy, fx = out_h / height, out_w / width
        return region, ((centre[0] - top) * fy, (centre[1] - left) * fx), (base_size[0] * fy, base_size[1] * fx)

    def _project(self, basis: np.ndarray, sample: np.ndarray) -> np.ndarray:
        return np.fft.fft((basis.T @ sample) * self.window[None, :], axis=1)

    def update(self, image: np.ndarray, centre: tuple[float, float], base_size: tuple[float, float],
               scale: float) -> None:
        """Learn from the target at ``centre`` and the current ``scale``."""
        lr = self.settings.scale_learning_rate
        sample = self._samples_once(image, centre, base_size, scale, reuse=True)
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
        sample_f = self._project(self.basis, self._samples_once(image, centre, base_size, scale, reuse=False))
        response_f = np.sum(self.numerator_f * sample_f, axis=0) / (self.denominator_f + self.settings.scale_lambda)
        response = np.real(np.fft.ifft(resize_spectrum(response_f, len(self.interp_exponents))))
        # the maximum on the interpolated grid, refined by a parabola through its neighbours
        # (the reference's do_poly_interp); without it a change under half a step (1 %) a
        # frame is rounded away and a slowly growing or shrinking target is followed late
        best = int(np.argmax(response))
        exponent = self.interp_exponents[best]
        if self.settings.scale_parabolic_refinement:
            n = len(response)
            left, centre, right = response[(best - 1) % n], response[best], response[(best + 1) % n]
            curvature = left - 2.0 * centre + right
            if curvature < 0:
                exponent += float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
        return float(self.settings.scale_step ** exponent)
