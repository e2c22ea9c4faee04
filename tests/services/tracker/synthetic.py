"""Synthetic frames for the tracker tests: a textured target moving over a textured background.

Deterministic (fixed seeds) so the real ECO-HC tracker gives the same boxes every run. An
optional grey occluder (a "pole") hides the target over a range of columns.
"""

from __future__ import annotations

import numpy as np

HEIGHT, WIDTH = 240, 320
TARGET_W, TARGET_H = 40, 80
START_X, TARGET_Y = 40, 80
SPEED_PX = 3


def _texture(seed: int, shape: tuple[int, int], cell: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, size=(shape[0] // cell + 1, shape[1] // cell + 1, 3), dtype=np.uint8)
    return np.repeat(np.repeat(coarse, cell, axis=0), cell, axis=1)[: shape[0], : shape[1]]


BACKGROUND = (_texture(1, (HEIGHT, WIDTH), 16) // 3 + 40).astype(np.uint8)
TARGET = _texture(2, (TARGET_H, TARGET_W), 8)


def target_box(index: int) -> tuple[float, float, float, float]:
    """Where the target is in frame ``index`` (0-based x, y, w, h)."""
    return (float(START_X + SPEED_PX * index), float(TARGET_Y), float(TARGET_W), float(TARGET_H))


def scene(index: int, occluder: tuple[int, int] | None = None) -> np.ndarray:
    """Frame ``index``; ``occluder`` = (x0, x1) columns painted flat grey over everything."""
    image = BACKGROUND.copy()
    x, y, w, h = (int(v) for v in target_box(index))
    x1 = min(x + w, WIDTH)
    if x1 > x:
        image[y:y + h, x:x1] = TARGET[:, : x1 - x]
    if occluder is not None:
        image[:, occluder[0]:occluder[1]] = 128
    return image
