"""Deterministic synthetic scenes for benchmarks and the drift experiment (no data files needed).

A textured "person" over a textured background, optionally with a second, differently textured
person (the distractor) walking in front of it. Depth is rendered too (background 4 m, target 2 m,
distractor 1.2 m) so the RGB-D path of the credibility evaluation is exercised.
"""

from __future__ import annotations

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

BoxXYWH = tuple[float, float, float, float]


class SceneSettings(BaseModel):
    """Geometry of a synthetic scene (pixels, frames)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    width: int = Field(default=320, gt=0)
    height: int = Field(default=240, gt=0)
    person_w: int = Field(default=40, gt=0, description="target and distractor width, px")
    person_h: int = Field(default=90, gt=0, description="target and distractor height, px")
    target_x: int = Field(default=140, description="target's left edge (it sways +-6 px about it)")
    person_y: int = Field(default=70, ge=0)
    distractor_speed: int = Field(default=4, gt=0, description="px a frame while walking")
    distractor_start: int = Field(default=30, ge=0, description="frame the distractor enters on the left")
    distractor_stop: int = Field(default=60, ge=0, description="frames it stands in front of the target")
    seed: int = Field(default=5, description="texture seed")


def _texture(rng: np.random.Generator, shape: tuple[int, int], cell: int, low: int, high: int) -> np.ndarray:
    coarse = rng.integers(low, high, size=(shape[0] // cell + 1, shape[1] // cell + 1, 3), dtype=np.uint8)
    return cv2.resize(coarse, (coarse.shape[1] * cell, coarse.shape[0] * cell),
                      interpolation=cv2.INTER_NEAREST)[: shape[0], : shape[1]]


class DistractorScene:
    """The target sways in place; a distractor walks in, covers it, stays, walks away."""

    def __init__(self, settings: SceneSettings | None = None) -> None:
        s = self.settings = settings or SceneSettings()
        rng = np.random.default_rng(s.seed)
        self.background = _texture(rng, (s.height, s.width), 16, 40, 160)
        self.target = _texture(rng, (s.person_h, s.person_w), 8, 0, 256)
        self.distractor = _texture(rng, (s.person_h, s.person_w), 6, 0, 256)[:, :, ::-1].copy()
        self.cover_x = s.target_x
        walk_in = (self.cover_x + s.person_w) // s.distractor_speed
        self.arrive = s.distractor_start + walk_in
        self.leave = self.arrive + s.distractor_stop

    def target_box(self, index: int) -> BoxXYWH:
        sway = round(6 * np.sin(index / 12.0))
        s = self.settings
        return (float(s.target_x + sway), float(s.person_y), float(s.person_w), float(s.person_h))

    def distractor_x(self, index: int) -> int | None:
        s = self.settings
        if index < s.distractor_start:
            return None
        if index < self.arrive:
            return -s.person_w + (index - s.distractor_start) * s.distractor_speed
        if index < self.leave:
            return self.cover_x
        x = self.cover_x + (index - self.leave) * s.distractor_speed
        return x if x < s.width else None

    def visible_fraction(self, index: int) -> float:
        tx = self.target_box(index)[0]
        dx = self.distractor_x(index)
        w = self.settings.person_w
        if dx is None:
            return 1.0
        covered = max(0.0, min(tx + w, dx + w) - max(tx, dx))
        return 1.0 - covered / w

    def frame(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H x W x 3 uint8) and depth (H x W uint16 mm) of frame ``index``."""
        s = self.settings
        rgb = self.background.copy()
        depth = np.full((s.height, s.width), 4000, np.uint16)
        for x, texture, mm in ((int(self.target_box(index)[0]), self.target, 2000),
                               (self.distractor_x(index), self.distractor, 1200)):
            if x is None:
                continue
            x0, x1 = max(x, 0), min(x + s.person_w, s.width)
            if x1 <= x0:
                continue
            rows = slice(s.person_y, s.person_y + s.person_h)
            rgb[rows, x0:x1] = texture[:, x0 - x:x1 - x]
            depth[rows, x0:x1] = mm
        return rgb, depth
