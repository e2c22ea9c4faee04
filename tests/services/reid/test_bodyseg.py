"""Upper-body segmentation on synthetic depth: a person before a wall, a neighbour beside them."""

from __future__ import annotations

import numpy as np
import pytest

from services.reid.bodyseg import (
    depth_in_metres,
    face_depth,
    geometric_upper_body,
    segment_upper_body,
)
from services.reid.settings import SegmentationSettings
from shared.schemas import Box

SETTINGS = SegmentationSettings()
WIDTH, HEIGHT = 640, 480
FACE = (295.0, 100.0, 50.0, 60.0)  # x, y, w, h of the target's face box
# Truth: head top (y 92) to the waist (2.6 face heights under the chin, y 316), arm to arm.
TRUTH = Box(x=248, y=92, w=392 - 248, h=316 - 92)
NEIGHBOUR_LEFT = 392  # the second person's shoulder touches the target's arm here


def _ellipse(mask: np.ndarray, cx: float, cy: float, rx: float, ry: float) -> None:
    yy, xx = np.mgrid[0:mask.shape[0], 0:mask.shape[1]]
    mask |= ((xx - cx) / rx) ** 2 + ((yy - cy) / ry) ** 2 <= 1.0


def scene(seed: int = 0, neighbour_m: float = 2.8, target_m: float = 2.0) -> np.ndarray:
    """uint16 depth (mm): wall at 4 m, the target at 2 m, a second person touching their arm."""
    rng = np.random.default_rng(seed)
    depth = np.full((HEIGHT, WIDTH), 4.0, np.float32)
    target = np.zeros((HEIGHT, WIDTH), bool)
    _ellipse(target, 320, 128, 28, 36)        # head with hair, top at y 92
    target[160:172, 310:330] = True            # neck
    target[172:316, 260:380] = True            # torso to the waist
    target[180:340, 248:260] = True            # arms, hands below the waist
    target[180:340, 380:392] = True
    target[316:, 265:375] = True               # hips and legs: same depth, not upper body
    neighbour = np.zeros_like(target)
    _ellipse(neighbour, 480, 150, 26, 34)
    neighbour[184:, NEIGHBOUR_LEFT:562] = True
    depth[neighbour] = neighbour_m
    depth[target] = target_m
    depth += rng.normal(0.0, 0.01, depth.shape).astype(np.float32)   # 1 cm sensor noise
    millimetres = np.round(depth * 1000.0).astype(np.uint16)
    millimetres[rng.random(depth.shape) < 0.03] = 0                   # 3 % missing readings
    return millimetres


def _box(result) -> Box:
    x, y, w, h = result.box
    return Box(x=x, y=y, w=w, h=h)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_torso_box_matches_the_truth_and_excludes_the_neighbour(seed: int) -> None:
    depth_m = depth_in_metres(scene(seed), 0.001)
    result = segment_upper_body(depth_m, FACE, (WIDTH, HEIGHT), SETTINGS)
    assert result.from_depth
    assert result.face_depth_m == pytest.approx(2.0, abs=0.02)
    box = _box(result)
    assert box.iou(TRUTH) >= 0.8, f"IoU {box.iou(TRUTH):.2f}, box {result.box}"
    assert box.x + box.w <= NEIGHBOUR_LEFT + 1
    assert box.y + box.h <= 330  # the legs are not part of the upper body


def test_a_neighbour_nearer_than_the_band_edge_is_still_excluded() -> None:
    depth_m = depth_in_metres(scene(neighbour_m=2.45), 0.001)  # 0.45 m behind: outside 0.35 band
    box = _box(segment_upper_body(depth_m, FACE, (WIDTH, HEIGHT), SETTINGS))
    assert box.iou(TRUTH) >= 0.8 and box.x + box.w <= NEIGHBOUR_LEFT + 1


def test_without_depth_the_geometric_fallback_is_used() -> None:
    result = segment_upper_body(None, FACE, (WIDTH, HEIGHT), SETTINGS)
    assert not result.from_depth and result.face_depth_m == -1.0
    assert result.box == geometric_upper_body(FACE, (WIDTH, HEIGHT), SETTINGS)
    x, y, w, h = result.box
    assert x < FACE[0] and x + w > FACE[0] + FACE[2] and y < FACE[1] and y + h > 250
    assert _box(result).iou(TRUTH) >= 0.6  # rougher, but on the same person


def test_a_face_without_valid_depth_falls_back() -> None:
    depth = scene()
    depth[90:170, 280:360] = 0  # no readings on the face (e.g. too close, IR absorbed)
    result = segment_upper_body(depth_in_metres(depth, 0.001), FACE, (WIDTH, HEIGHT), SETTINGS)
    assert not result.from_depth


def test_fallback_is_clipped_to_the_image() -> None:
    x, y, w, h = geometric_upper_body((600.0, 400.0, 60.0, 70.0), (WIDTH, HEIGHT), SETTINGS)
    assert x >= 0 and y >= 0 and x + w <= WIDTH and y + h <= HEIGHT and w > 0 and h > 0


def test_face_depth_ignores_holes_and_nan() -> None:
    depth_m = np.full((100, 100), np.nan, np.float32)
    depth_m[40:60, 40:60] = 1.5
    depth_m[45:50, 45:50] = np.nan
    assert face_depth(depth_m, (30, 30, 40, 40), 0.5) == pytest.approx(1.5)
    assert face_depth(np.full((100, 100), np.nan, np.float32), (30, 30, 40, 40), 0.5) is None
    assert face_depth(None, (30, 30, 40, 40), 0.5) is None


def test_depth_in_metres_marks_zero_as_missing() -> None:
    metres = depth_in_metres(np.array([[0, 1500]], np.uint16), 0.001)
    assert np.isnan(metres[0, 0]) and metres[0, 1] == pytest.approx(1.5)
