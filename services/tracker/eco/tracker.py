"""The ECO-HC tracker: initialise on a box, localise per frame, learn when the caller allows."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from .features import FeatureExtractor, support_size
from .filter_training import FilterTrainer
from .fourier import (
    gaussian_label,
    half_spectrum,
    interpolation_coefficients,
    shift_phase,
)
from .joint_training import joint_training
from .layout import FrequencyLayout
from .localisation import Peak, PeakFinder
from .patches import sample_patch
from .projection import pca_projection, project
from .regularisation import RegularisationOperator, regularisation_filter
from .sample_space import SampleSpace
from .scale_filter import ScaleFilter
from .settings import EcoSettings
from .threads import pin_threads

STAGES = ("features", "fft", "localisation", "scale", "sample_space", "training")


@dataclass(frozen=True)
class TrackResult:
    """Outcome of ``EcoTracker.track`` on one frame.

    ``response`` is the summed detection score sampled on the search region's spatial grid:
    float32 (Ny, Nx), ``fftshift``-ed so index (Ny//2, Nx//2) is zero displacement from the
    search centre. Grid step (both axes) is ``response_cell_px`` image pixels; cell (i, j)
    is the displacement ((i - Ny//2), (j - Nx//2)) * response_cell_px (rows = y). It is not
    upsampled, so PSR over it is defined on this fixed grid.
    """

    box: tuple[float, float, float, float]  # (x, y, w, h), 0-based top-left, image pixels
    response: np.ndarray
    response_cell_px: float
    peak_value: float  # score at the (Newton-refined) peak
    peak_xy: tuple[float, float]  # image position of the peak (= new target centre)
    scale: float  # target size relative to the initial one


@dataclass
class _Detection:
    """What ``learn`` needs from the last ``track``: the projected sample and its geometry."""

    sample: np.ndarray
    sample_centre: tuple[float, float]
    pixel_scale: float
    image: np.ndarray = field(repr=False)


class EcoTracker:
    """ECO-HC (hand-crafted features) on RGB (H, W, 3) uint8 or grey (H, W) uint8 frames."""

    def __init__(self, settings: EcoSettings | None = None) -> None:
        self.settings = settings or EcoSettings()
        if self.settings.num_threads is not None:
            pin_threads(self.settings.num_threads)
        self.stage_seconds = dict.fromkeys(STAGES, 0.0)  # CPU seconds spent per stage (profiling)
        self.initialized = False
        self._pending: _Detection | None = None

    # ------------------------------------------------------------------ set-up --------------
    def initialize(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
        """Start tracking the (x, y, w, h) box (0-based top-left, pixels) of ``image``."""
        s = self.settings
        x, y, w, h = (float(v) for v in box)
        if not (w > 0 and h > 0 and all(math.isfinite(v) for v in (x, y, w, h))):
            raise ValueError(f"invalid initial box {box}")
        self.colour = image.ndim == 3 and image.shape[2] == 3
        image = self._prepare(image)
        self.position = (y + h / 2.0, x + w / 2.0)
        self.target_size = (h, w)
        search_area = h * w * s.search_area_scale**2
        if search_area > s.max_image_sample_size:
            self.scale = math.sqrt(search_area / s.max_image_sample_size)
        elif search_area < s.min_image_sample_size:
            self.scale = math.sqrt(search_area / s.min_image_sample_size)
        else:
            self.scale = 1.0
        self.initial_scale = self.scale
        self.base_target_size = (h / self.scale, w / self.scale)
        desired = math.sqrt(self.base_target_size[0] * self.base_target_size[1]) * s.search_area_scale
        self.support = support_size(desired, s)
        self.extractor = FeatureExtractor(s, self.support, self.colour)
        self.layout = FrequencyLayout(self.extractor.block_sizes, self.extractor.projected_channels)
        self.interpolation = [interpolation_coefficients(ny, nx, s.interpolation_bicubic_a)[:, :, None]
                              for ny, nx in self.extractor.block_sizes]
        sigma = (math.sqrt(math.floor(self.base_target_size[0]) * math.floor(self.base_target_size[1]))
                 * s.output_sigma_factor)
        self.label = gaussian_label(self.layout.ny, self.layout.nx, (sigma, sigma), (self.support, self.support))
        self.reg = RegularisationOperator(regularisation_filter((self.support,) * 2, self.base_target_size, s),
                                          self.layout)
        self.finder = PeakFinder(self.layout.ny, self.layout.nx, s.newton_iterations)
        self.trainer = FilterTrainer(self.layout, self.reg, self.label, s)
        self.space = SampleSpace(self.layout, s.num_samples, s.learning_rate)
        self.scale_filter = ScaleFilter(s, self.base_target_size)
        step = s.scale_step
        self.min_scale = step ** math.ceil(math.log(5.0 / self.support) / math.log(step))
        self.max_scale = step ** math.floor(
            math.log(min(image.shape[0] / self.base_target_size[0], image.shape[1] / self.base_target_size[1]))
            / math.log(step))
        self.max_scale = max(self.max_scale, self.scale)

        blocks, centre, pixel_scale = self._features(image, self.position, self.scale)
        self.projections = [pca_projection(b, c) for b, c in zip(blocks, self.extractor.projected_channels)]
        # the sampled window's centre is rounded: shift the sample so the target is centred
        period = pixel_scale * self.support
        offset = ((self.position[0] - centre[0]) / period, (self.position[1] - centre[1]) / period)
        raw_spectra = [self._spectrum(b, i) * shift_phase(ny, nx, offset)[:, :, None]
                       for i, (b, (ny, nx)) in enumerate(zip(blocks, self.extractor.block_sizes))]
        self.filters, self.projections = joint_training(raw_spectra, self.projections, self.layout, self.reg,
                                                        self.label, s)
        sample = self.layout.assemble([project(x, p) for x, p in zip(raw_spectra, self.projections)])
        self.space.update(sample)
        self.sample_energy = np.abs(sample) ** 2
        self.scale_filter.update(image, self.position, self.base_target_size, self.scale)
        self.frames_learned = 1
        self.frames_tracked = 0
        self.frames_since_training = 0
        self.image_shape = image.shape[:2]
        self._pending = None
        self.initialized = True

    # ------------------------------------------------------------------ per frame -----------
    def track(self, image: np.ndarray, estimate_scale: bool = True) -> TrackResult:
        """Localise the target in ``image``; the model is not changed (see ``learn``).

        Every ``scale_check_every``-th frame the search samples at the neighbouring scales are
        scored too and the best of the three wins (position, scale and the sample to learn).

        ``estimate_scale=False`` keeps the current size and skips the scale check: while the
        target is hidden the scale filter sees only the occluder and would shrink the box (and
        with it the search region) until the person can no longer be found when they come back.

        Keeps a reference to ``image`` (not a copy) until the next ``track``/``learn`` for the
        scale-filter update, so the caller must not overwrite the buffer in between.
        """
        if not self.initialized:
            raise RuntimeError("track() before initialize()")
        image = self._prepare(image)
        self.scale_filter.new_frame()
        s = self.settings
        self.frames_tracked += 1
        peak, sample, centre, pixel_scale = self._detect(image, self.scale)
        factor = 1.0
        checked = estimate_scale and s.scale_check_every > 0 and self.frames_tracked % s.scale_check_every == 0
        if checked:
            for f in (1.0 / s.scale_check_step, s.scale_check_step):
                candidate = self._detect(image, self.scale * f)
                if candidate[0].value > peak.value:
                    (peak, sample, centre, pixel_scale), factor = candidate, f
        cell_px = pixel_scale * self.support / self.layout.ny
        y = min(max(centre[0] + peak.displacement[0] * cell_px, 0.0), float(image.shape[0]))
        x = min(max(centre[1] + peak.displacement[1] * cell_px, 0.0), float(image.shape[1]))
        self.position = (y, x)
        t2 = time.process_time()
        if factor != 1.0:
            self.scale = float(np.clip(self.scale * factor, self.min_scale, self.max_scale))
        elif estimate_scale and not (checked and not s.scale_check_filter):
            change = self.scale_filter.estimate(image, self.position, self.base_target_size, self.scale)
            self.scale = float(np.clip(self.scale * change, self.min_scale, self.max_scale))
        self.target_size = (self.base_target_size[0] * self.scale, self.base_target_size[1] * self.scale)
        self._add_time("scale", time.process_time() - t2)
        self._pending = _Detection(sample, centre, pixel_scale, image)
        h, w = self.target_size
        return TrackResult(
            box=(x - w / 2.0, y - h / 2.0, w, h),
            response=np.fft.fftshift(peak.response).astype(np.float32),
            response_cell_px=float(cell_px),
            peak_value=peak.value,
            peak_xy=(x, y),
            scale=self.scale / self.initial_scale,
        )

    def learn(self) -> bool:
        """Add the last tracked frame to the model; returns True if the filter was trained.

        Uses the sample extracted by the last ``track`` (shifted so the new position is at its
        centre), updates the sample space, trains the filter when due (every frame for the
        first ``skip_after_frame`` frames, then every ``train_gap + 1``-th learn call) and
        updates the scale filter. A second call for the same frame does nothing.
        """
        if self._pending is None:
            return False
        s = self.settings
        pending, self._pending = self._pending, None
        t0 = time.process_time()
        period = pending.pixel_scale * self.support
        shift = ((self.position[0] - pending.sample_centre[0]) / period,
                 (self.position[1] - pending.sample_centre[1]) / period)
        sample = pending.sample * shift_phase(self.layout.ny, self.layout.nx, shift)[:, :, None]
        self.space.update(sample)
        self.sample_energy = (1.0 - s.learning_rate) * self.sample_energy + s.learning_rate * np.abs(sample) ** 2
        self.frames_learned += 1
        t1 = time.process_time()
        trained = self.frames_learned < s.skip_after_frame or self.frames_since_training >= s.train_gap
        if trained:
            self.filters = self.trainer.train(self.filters, self.space, self.sample_energy)
            self.frames_since_training = 0
        else:
            self.frames_since_training += 1
        t2 = time.process_time()
        self.scale_filter.update(pending.image, self.position, self.base_target_size, self.scale)
        t3 = time.process_time()
        self._add_time("sample_space", t1 - t0)
        self._add_time("training", t2 - t1)
        self._add_time("scale", t3 - t2)
        return trained

    # ------------------------------------------------------------------ helpers -------------
    def _prepare(self, image: np.ndarray) -> np.ndarray:
        """The frame as uint8 in the tracker's colour mode (RGB or grey)."""
        if image.dtype != np.uint8:
            raise ValueError(f"expected a uint8 image, got {image.dtype}")
        if image.ndim == 3 and image.shape[2] == 1:
            image = image[:, :, 0]
        if self.colour and image.ndim == 2:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        if not self.colour and image.ndim == 3:
            return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        if image.ndim == 3 and image.shape[2] != 3:
            raise ValueError(f"expected RGB (H, W, 3) or grey (H, W), got {image.shape}")
        return image

    def _features(self, image: np.ndarray, centre: tuple[float, float], scale: float
                  ) -> tuple[list[np.ndarray], tuple[float, float], float]:
        t0 = time.process_time()
        side = self.support * scale
        patch, actual_centre, pixel_scale = sample_patch(image, centre, (side, side), (self.support, self.support))
        blocks = self.extractor.extract(patch)
        self._add_time("features", time.process_time() - t0)
        return blocks, actual_centre, 0.5 * (pixel_scale[0] + pixel_scale[1])

    def _detect(self, image: np.ndarray, scale: float) -> tuple[Peak, np.ndarray, tuple[float, float], float]:
        """Score peak of the search sample at ``scale`` around the current position, with the sample."""
        blocks, centre, pixel_scale = self._features(image, self.position, scale)
        t0 = time.process_time()
        sample = self.layout.assemble([self._spectrum(project(b, p), i)
                                       for i, (b, p) in enumerate(zip(blocks, self.projections))])
        t1 = time.process_time()
        peak = self.finder.find(np.einsum("ijc,ijc->ij", sample, self.filters))
        self._add_time("fft", t1 - t0)
        self._add_time("localisation", time.process_time() - t1)
        return peak, sample, centre, pixel_scale

    def _spectrum(self, block: np.ndarray, index: int) -> np.ndarray:
        """Interpolated Fourier series (half spectrum) of one spatial feature block."""
        return half_spectrum(block) * self.interpolation[index]

    def _add_time(self, stage: str, seconds: float) -> None:
        self.stage_seconds[stage] += seconds
