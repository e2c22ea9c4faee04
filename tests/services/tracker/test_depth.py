"""Robust target depth: central region, percentile, invalid readings -> -1."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from services.tracker.depth import (
    INVALID_DEPTH,
    DepthSettings,
    central_region,
    target_depth,
)

SETTINGS = DepthSettings()
SCALE = 0.001  # millimetres


def person_scene(person_mm: int = 2000, background_mm: int = 6000) -> np.ndarray:
    depth = np.full((120, 160), background_mm, dtype=np.uint16)
    depth[20:100, 60:100] = person_mm
    return depth


def test_median_of_central_region_ignores_background_at_box_edges() -> None:
    depth = person_scene()
    # box bigger than the person: the outer ring is background (6 m, also out of range)
    assert target_depth(depth, (50.0, 10.0, 60.0, 100.0), SCALE, SETTINGS) == pytest.approx(2.0)


def test_zero_readings_are_ignored() -> None:
    depth = person_scene()
    depth[40:60, 70:90] = 0  # hole in the depth (IR shadow)
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), SCALE, SETTINGS) == pytest.approx(2.0)


def test_no_valid_pixels_is_invalid() -> None:
    depth = np.zeros((120, 160), dtype=np.uint16)
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), SCALE, SETTINGS) == INVALID_DEPTH


def test_out_of_range_is_invalid() -> None:
    far = person_scene(person_mm=6000)
    near = person_scene(person_mm=200)
    box = (60.0, 20.0, 40.0, 80.0)
    assert target_depth(far, box, SCALE, SETTINGS) == INVALID_DEPTH
    assert target_depth(near, box, SCALE, SETTINGS) == INVALID_DEPTH


def test_too_few_valid_pixels_is_invalid() -> None:
    depth = np.zeros((120, 160), dtype=np.uint16)
    depth[60, 80] = 2000  # one pixel out of 20 x 40 in the central region
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), SCALE, SETTINGS) == INVALID_DEPTH


def test_nan_pixels_in_float_depth_are_ignored() -> None:
    depth = person_scene().astype(np.float32)
    depth[40:50, :] = np.nan
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), SCALE, SETTINGS) == pytest.approx(2.0)
    assert target_depth(np.full((120, 160), np.nan, np.float32), (60.0, 20.0, 40.0, 80.0), SCALE,
                        SETTINGS) == INVALID_DEPTH


def test_box_outside_image_is_invalid() -> None:
    depth = person_scene()
    assert target_depth(depth, (500.0, 500.0, 40.0, 80.0), SCALE, SETTINGS) == INVALID_DEPTH
    assert central_region((-100.0, -100.0, 20.0, 20.0), (120, 160), 0.5) is None


def test_box_partly_outside_uses_visible_part() -> None:
    depth = person_scene()
    depth[:, :] = 3000
    assert target_depth(depth, (140.0, 100.0, 60.0, 60.0), SCALE, SETTINGS) == pytest.approx(3.0)


def test_occluder_in_front_moves_the_statistic() -> None:
    """A pole covering most of the central region turns into a depth jump."""
    depth = person_scene(person_mm=3000)
    depth[:, 65:95] = 1000
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), SCALE, SETTINGS) == pytest.approx(1.0)


def test_depth_scale_applies() -> None:
    depth = person_scene(person_mm=200)  # 200 units of 1 cm = 2 m
    assert target_depth(depth, (60.0, 20.0, 40.0, 80.0), 0.01, SETTINGS) == pytest.approx(2.0)


def test_wrong_rank_raises() -> None:
    with pytest.raises(ValueError):
        target_depth(np.zeros((4, 4, 3), np.uint16), (0.0, 0.0, 2.0, 2.0), SCALE, SETTINGS)


def test_settings_validate_range() -> None:
    with pytest.raises(ValidationError):
        DepthSettings(min_m=3.0, max_m=2.0)
