"""fHOG and Color Names features on synthetic images."""

from __future__ import annotations

import numpy as np
import pytest

from services.tracker.eco.features.colornames import (
    cell_average,
    color_names,
    color_names_index,
    color_names_table,
    intensity_features,
    intensity_table,
)
from services.tracker.eco.features.fhog import fhog, fhog_batch


def ramp(angle_deg: float, size: int = 60) -> np.ndarray:
    """uint8 grey ramp whose intensity increases along ``angle_deg`` (x right, y down)."""
    y, x = np.mgrid[0:size, 0:size].astype(np.float64)
    theta = np.deg2rad(angle_deg)
    c = (size - 1) / 2.0
    values = 128 + 1.5 * ((x - c) * np.cos(theta) + (y - c) * np.sin(theta))
    return np.clip(values, 0, 255).astype(np.uint8)


def test_fhog_shape_colour_grey_and_batch() -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (66, 90, 3), dtype=np.uint8)
    assert fhog(rgb, 6).shape == (11, 15, 31)
    assert fhog(rgb[:, :, 0], 6).shape == (11, 15, 31)
    assert fhog(rgb, 4).shape == (16, 22, 31)
    batch = fhog_batch(np.stack([rgb, rgb[::-1]]), 6)
    assert batch.shape == (2, 11, 15, 31)
    np.testing.assert_allclose(batch[0], fhog(rgb, 6), atol=1e-6)
    assert fhog(rgb, 6).dtype == np.float32


@pytest.mark.parametrize("angle", [0.0, 40.0, 100.0, 180.0, 260.0, 320.0])
def test_fhog_orientation_response(angle: float) -> None:
    features = fhog(ramp(angle), 6)
    interior = features[2:-2, 2:-2]
    sensitive = interior[..., :18].mean(axis=(0, 1))
    insensitive = interior[..., 18:27].mean(axis=(0, 1))
    expected_bin = round(angle / 20.0) % 18
    assert int(np.argmax(sensitive)) == expected_bin
    assert int(np.argmax(insensitive)) == expected_bin % 9
    # a ramp votes into its own bin (angle at a bin centre; uint8 rounding spreads it a little)
    assert sensitive[(expected_bin + 2) % 18] < 0.05 * sensitive[expected_bin]
    assert np.all(interior[..., 27:] > 0)  # texture channels see the gradient energy


def test_fhog_opposite_gradients_share_insensitive_bin() -> None:
    a = fhog(ramp(30.0), 6)[2:-2, 2:-2]
    b = fhog(ramp(210.0), 6)[2:-2, 2:-2]
    assert np.argmax(a[..., :18].mean((0, 1))) != np.argmax(b[..., :18].mean((0, 1)))
    np.testing.assert_allclose(a[..., 18:27].mean((0, 1)), b[..., 18:27].mean((0, 1)), rtol=1e-3, atol=1e-5)


def test_fhog_flat_image_is_zero_and_clipped() -> None:
    assert np.all(fhog(np.full((48, 48, 3), 128, np.uint8), 6) == 0)
    rng = np.random.default_rng(2)
    noisy = fhog(rng.integers(0, 256, (60, 60, 3), dtype=np.uint8), 6)
    assert noisy[..., :27].max() <= 0.5 * 4 * 0.2 + 1e-6  # 4 normalisations of values clipped at 0.2, halved


def test_color_names_index_and_rgb_order() -> None:
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    np.testing.assert_array_equal(color_names_index(rgb), r // 8 + 32 * (g // 8) + 1024 * (b // 8))
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 255
    assert color_names_index(red)[0, 0] == 31
    blue = red[..., ::-1].copy()
    assert color_names_index(blue)[0, 0] == 31 * 1024
    table = color_names_table()
    assert table.shape == (32768, 10)
    np.testing.assert_allclose(color_names(red, 4)[0, 0], table[31], rtol=1e-6)
    assert not np.allclose(color_names(red, 4), color_names(blue, 4))


def test_cell_average_and_intensity_table() -> None:
    rng = np.random.default_rng(4)
    values = rng.random((16, 12, 3)).astype(np.float32)
    averaged = cell_average(values, 4)
    assert averaged.shape == (4, 3, 3)
    np.testing.assert_allclose(averaged[1, 2], values[4:8, 8:12].mean(axis=(0, 1)), rtol=1e-5)
    grey = rng.integers(0, 256, (8, 8), dtype=np.uint8)
    features = intensity_features(grey, 4)
    assert features.shape == (2, 2, 5)
    np.testing.assert_allclose(features[0, 0], intensity_table()[grey[:4, :4]].mean(axis=(0, 1)), rtol=1e-5)
