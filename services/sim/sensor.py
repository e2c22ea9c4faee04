"""Kinect-like sensor effects: depth noise, a disparity grid, holes at depth edges, a valid range, colour grain.

Depth noise is Gaussian with sigma = ``sigma_per_m2 * z**2`` (the classic structured-light
model, ~1.5 mm at 1 m, ~24 mm at 4 m). The reading then snaps to the sensor's disparity grid: a
structured-light or stereo camera measures disparity in sub-pixel steps and reports
``z = disparity_resolution / n`` for a whole ``n``, so its depth steps grow with ``z**2`` (Kinect:
2.9 mm at 1 m, 46 mm at 4 m, about 7 cm at 5 m, as Khoshelham & Elberink 2012 measured). Real
depth streams therefore hold few distinct values per distance, which is also why they compress
well; a simulator without the grid would overstate the entropy of its recordings.

Pixels next to a depth discontinuity read 0 with
probability ``edge_hole_probability``; readings outside [min_range_m, max_range_m] read 0.
Random fields come from banks drawn once from the seed and sampled at a random offset per frame,
so a frame costs no fresh random numbers beyond two integers and stays deterministic.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

_PAD = 64


class SensorSettings(BaseModel):
    """Noise model of the simulated RGB-D camera."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    sigma_per_m2: float = Field(default=1.5e-3, ge=0, description="depth sigma = this * z^2 (m)")
    min_range_m: float = Field(default=0.5, gt=0, description="closer readings are 0")
    max_range_m: float = Field(default=4.5, gt=0, description="farther readings are 0")
    disparity_resolution: float = Field(
        default=348.0, ge=0,
        description="readings lie on z = this / n (m) for whole n: focal length (580 px) x baseline "
                    "(0.075 m) x sub-pixel steps (8), Kinect's; 0 = no grid")
    edge_jump_m: float = Field(default=0.08, gt=0, description="3x3 depth spread that counts as an edge")
    edge_hole_probability: float = Field(default=0.6, ge=0, le=1, description="edge pixel -> 0")
    dropout_probability: float = Field(default=0.002, ge=0, le=1, description="any pixel -> 0")
    colour_grain: float = Field(default=2.5, ge=0, description="colour noise sigma, grey levels")


def depth_sigma(settings: SensorSettings, z_m: np.ndarray | float) -> np.ndarray | float:
    """Standard deviation of one depth reading at distance ``z_m``."""
    return settings.sigma_per_m2 * np.square(z_m)


class Sensor:
    """Applies :class:`SensorSettings` to rendered buffers."""

    def __init__(self, settings: SensorSettings, width: int, height: int, rng: np.random.Generator) -> None:
        self.settings = settings
        self.width, self.height = width, height
        shape = (height + _PAD, width + _PAD)
        # sigma = k z^2: the bank holds k * N(0, 1) so a frame's noise is z^2 * window.
        self.noise_bank = rng.standard_normal(shape, dtype=np.float32) * np.float32(settings.sigma_per_m2)
        uniform = rng.random(shape, dtype=np.float32)
        self.edge_hole_bank = np.where(uniform < settings.edge_hole_probability, 255, 0).astype(np.uint8)
        self.dropout_bank = np.where(uniform > 1.0 - settings.dropout_probability, 255, 0).astype(np.uint8)
        grain = rng.standard_normal(shape + (3,), dtype=np.float32) * np.float32(settings.colour_grain)
        self.grain_up = np.clip(grain, 0, 255).astype(np.uint8)
        self.grain_down = np.clip(-grain, 0, 255).astype(np.uint8)
        self.kernel = np.ones((3, 3), np.uint8)

    def _window(self, bank: np.ndarray, offset: np.ndarray) -> np.ndarray:
        dy, dx = int(offset[0]), int(offset[1])
        return bank[dy:dy + self.height, dx:dx + self.width]

    def depth_mm(self, depth_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """True depth (float32 metres; inf or NaN = nothing) -> reading (uint16 mm, 0 = none)."""
        s = self.settings
        offsets = rng.integers(0, _PAD, size=(2, 2))
        z = np.ascontiguousarray(depth_m, dtype=np.float32)
        valid = cv2.inRange(z, s.min_range_m, s.max_range_m)   # NaN and inf fall outside
        z = np.fmin(z, np.float32(s.max_range_m + 1.0))   # NaN/inf -> just beyond range
        spread = cv2.morphologyEx(z, cv2.MORPH_GRADIENT, self.kernel)
        # OpenCV compares with a scalar src2 too; its stubs list only arrays
        edges = cv2.compare(spread, s.edge_jump_m, cv2.CMP_GT)  # type: ignore[call-overload]
        holes = cv2.bitwise_or(cv2.bitwise_and(edges, self._window(self.edge_hole_bank, offsets[0])),
                               self._window(self.dropout_bank, offsets[1]))
        valid = cv2.subtract(valid, holes)
        noise = cv2.multiply(cv2.multiply(z, z), self._window(self.noise_bank, offsets[0]))
        if s.disparity_resolution > 0:
            millimetres = self._on_disparity_grid(cv2.add(z, noise))
        else:
            millimetres = cv2.addWeighted(z, 1000.0, noise, 1000.0, 0.0, dtype=cv2.CV_16U)   # rounds, >= 0
        out = np.zeros((self.height, self.width), np.uint16)
        cv2.copyTo(millimetres, valid, out)
        return out

    def _on_disparity_grid(self, z_m: np.ndarray) -> np.ndarray:
        """Noisy depth (float32 m) -> the nearest reading on the disparity grid (uint16 mm).

        OpenCV rounds on conversion and gives 0 for a division by 0, so a zero step reads 0.
        """
        resolution = self.settings.disparity_resolution
        steps = cv2.divide(resolution, z_m, dtype=cv2.CV_32S)
        return cv2.divide(1000.0 * resolution, steps.astype(np.float32), dtype=cv2.CV_16U)

    def colour(self, packed: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Packed colours (H, W) uint32 -> (H, W, 3) uint8 RGB with sensor grain."""
        rgba = packed.view(np.uint8).reshape(packed.shape + (4,))
        rgb = cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)
        offset = rng.integers(0, _PAD, size=2)
        cv2.add(rgb, self._window(self.grain_up, offset), dst=rgb)
        cv2.subtract(rgb, self._window(self.grain_down, offset[::-1]), dst=rgb)
        return rgb
