"""Procedural textures (clothes, floors, walls, hair) and their lookup.

A texture is a square float32 RGB tile (side a power of two, values 0-255) repeated over a surface
with ``texel_m`` metres per texel. All randomness comes from the generator passed in, so textures
are deterministic for a seed. Lookup is a wrap-around gather (``& (side - 1)``), no filtering.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Pattern = Literal["solid", "stripes", "vstripes", "checks", "plaid", "denim", "tiles", "wood",
                  "paint", "hair", "knit"]
RGB = tuple[int, int, int]


class TextureSpec(BaseModel):
    """How a surface looks: a pattern, its colours and its physical scale."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    pattern: Pattern = Field(default="solid", description="procedural pattern")
    colour: RGB = Field(default=(180, 180, 180), description="main colour, RGB 0-255")
    colour2: RGB = Field(default=(60, 60, 60), description="second colour (stripes, grout, ...)")
    period_m: float = Field(default=0.08, gt=0, description="pattern period (stripe pair, tile, plank)")
    noise: float = Field(default=8.0, ge=0, description="grain amplitude, grey levels")


SHADE_LEVELS = 32
"""Number of pre-shaded copies of every texture (shade 0 .. ``MAX_SHADE``)."""
MAX_SHADE = 1.6


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) colours 0-255 -> (...) uint32 whose little-endian bytes are R, G, B, 255."""
    rgb = np.asarray(rgb, np.float32)
    rgba = np.full(rgb.shape[:-1] + (4,), 255, np.uint8)
    rgba[..., :3] = np.minimum(rgb + np.float32(0.5), np.float32(255.0))   # inputs are >= 0
    return rgba.view("<u4")[..., 0]


def shade_levels(shade: np.ndarray | float | np.floating) -> np.ndarray | int:
    """Light factor -> index of the pre-shaded copy."""
    scale = np.float32((SHADE_LEVELS - 1) / MAX_SHADE)
    if isinstance(shade, np.ndarray):
        return np.clip(shade * scale + np.float32(0.5), 0, SHADE_LEVELS - 1).astype(np.int32)
    return int(min(max(shade * float(scale) + 0.5, 0), SHADE_LEVELS - 1))


def shaded_table(colours: np.ndarray) -> np.ndarray:
    """(N, 3) colours -> (SHADE_LEVELS * N,) packed colours, level-major."""
    factors = np.linspace(0.0, MAX_SHADE, SHADE_LEVELS, dtype=np.float32)
    return pack_rgb(factors[:, None, None] * colours[None, :, :]).reshape(-1)


@dataclass(frozen=True)
class Texture:
    """A repeating RGB tile ready for lookup, stored pre-shaded and packed (see :func:`pack_rgb`)."""

    table: np.ndarray  # (SHADE_LEVELS * side * side,) uint32
    side: int
    texel_m: float

    def sample(self, s: np.ndarray, t: np.ndarray, shade: np.ndarray | float) -> np.ndarray:
        """Packed colours at surface coordinates ``s`` (across) and ``t`` (up), metres."""
        inv = np.float32(1.0 / self.texel_m)
        mask = self.side - 1
        index = ((t * -inv).astype(np.int32) & mask) * self.side
        index += (s * inv).astype(np.int32) & mask
        index += shade_levels(shade) * (self.side * self.side)
        return np.take(self.table, index, mode="clip")   # clip: garbage coordinates stay in bounds


def _wrap_blur(image: np.ndarray, sigma_x: float, sigma_y: float) -> np.ndarray:
    """Gaussian blur that wraps around the tile edges (so the tile repeats seamlessly)."""
    pad = int(3 * max(sigma_x, sigma_y)) + 1
    side = image.shape[0]
    reps = pad // side + 1
    big = np.tile(image, (2 * reps + 1, 2 * reps + 1))
    big = cv2.GaussianBlur(big, (0, 0), sigmaX=sigma_x, sigmaY=sigma_y)
    return big[reps * side:(reps + 1) * side, reps * side:(reps + 1) * side].copy()


def _grain(rng: np.random.Generator, side: int, amplitude: float, blur: float) -> np.ndarray:
    noise = rng.standard_normal((side, side)).astype(np.float32)
    if blur > 0:
        noise = _wrap_blur(noise, blur, blur)
        noise /= max(float(noise.std()), 1e-6)
    return noise * np.float32(amplitude)


def make_texture(spec: TextureSpec, rng: np.random.Generator, side: int = 128) -> Texture:
    """Render ``spec`` into a tile; one pattern period spans the tile an integer number of times."""
    c1 = np.array(spec.colour, np.float32)
    c2 = np.array(spec.colour2, np.float32)
    jj, ii = np.meshgrid(np.arange(side), np.arange(side))
    periods = {"stripes": 8, "vstripes": 8, "checks": 4, "plaid": 4, "tiles": 2, "wood": 4, "knit": 16}
    repeats = periods.get(spec.pattern, 1)
    texel_m = spec.period_m * repeats / side if spec.pattern in periods else 0.01
    step = side // repeats
    weight = np.zeros((side, side), np.float32)   # 0 -> colour, 1 -> colour2
    blur = 0.0
    amplitude = spec.noise
    if spec.pattern == "stripes":
        weight = ((ii % step) < step // 2).astype(np.float32)
    elif spec.pattern == "vstripes":
        weight = ((jj % step) < step // 2).astype(np.float32)
    elif spec.pattern == "checks":
        weight = (((ii // (step // 2)) + (jj // (step // 2))) % 2).astype(np.float32)
    elif spec.pattern == "plaid":
        band = step // 4
        weight = 0.5 * ((ii % step) < band) + 0.5 * ((jj % step) < band)
        weight = weight.astype(np.float32)
    elif spec.pattern == "tiles":
        grout = max(1, step // 24)
        weight = (((ii % step) < grout) | ((jj % step) < grout)).astype(np.float32)
        tile_tone = _grain(rng, repeats, 6.0, 0)[ii // step, jj // step]
        weight = weight - tile_tone / 255.0
    elif spec.pattern == "wood":
        plank = (ii // step)
        offsets = rng.uniform(0, side, repeats)[plank]
        rings = np.sin((jj + offsets) * (2 * np.pi / side) * 3 + _grain(rng, side, 1.5, 6.0))
        weight = (0.25 + 0.2 * rings).astype(np.float32)
        weight[(ii % step) == 0] = 1.0
    elif spec.pattern == "knit":
        wave = np.sin(ii * (2 * np.pi / step)) * np.sin(jj * (2 * np.pi / step))
        weight = (0.2 + 0.2 * wave).astype(np.float32)
    elif spec.pattern == "denim":
        weight = ((ii + jj) % 4 < 2).astype(np.float32) * 0.15
    elif spec.pattern == "paint":
        blur = 12.0
        amplitude = spec.noise * 0.5
    elif spec.pattern == "hair":
        streaks = _grain(rng, side, 1.0, 0)
        streaks = _wrap_blur(streaks, 0.6, 10.0)
        weight = np.clip(0.5 + 0.25 * streaks / max(float(streaks.std()), 1e-6), 0, 1)
    weight = np.clip(weight, 0.0, 1.0)[..., None]
    tile = c1 * (1.0 - weight) + c2 * weight
    tile += _grain(rng, side, amplitude, blur)[..., None]
    tile = np.clip(tile, 0, 255).astype(np.float32)
    return Texture(shaded_table(tile.reshape(-1, 3)), side, texel_m)
