"""Depth agrees with the geometry within the noise model; ground truth agrees with the pixels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim.sensor import SensorSettings, depth_sigma
from tests.services.sim.sim_studio import mask_box

SENSOR = SensorSettings()


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0, 4.0])
def test_target_depth_matches_truth(studio, distance: float) -> None:
    shot = studio.shoot((studio.camera_x() + distance, 0.0))
    pitch = math.radians(studio.camera.pitch_deg)
    rise = 1.25 - studio.camera.mount_height_m
    # Truth: optical-axis depth of the body axis at chest height (the camera looks 10 deg up).
    assert shot.distance == pytest.approx(distance * math.cos(pitch) + rise * math.sin(pitch), abs=0.005)
    chest_row = shot.view.project(shot.view.to_camera(np.array([[studio.camera_x() + distance, 0.0, 1.25]])))[0]
    u, v = int(round(chest_row[0])), int(round(chest_row[1]))
    patch = shot.depth_mm[v - 3:v + 4, u - 3:u + 4].astype(np.float64) / 1000.0
    readings = patch[patch > 0]
    assert readings.size >= 25
    # The chest surface is the torso's front: the body axis minus the torso half-depth (0.11 m).
    surface = (distance - 0.11) * math.cos(pitch) + rise * math.sin(pitch)
    sigma = depth_sigma(SENSOR, surface)
    assert abs(float(np.median(readings)) - surface) < 3 * sigma + 0.006
    assert float(np.std(readings)) < 2.5 * sigma + 0.001


def test_noise_follows_model_on_flat_wall(studio) -> None:
    """Per-pixel depth noise on a wall 3 m away has the model's sigma (k z^2) and zero mean."""
    shot = studio.shoot((8.5, -3.5), robot=(6.0, 0.0, 0.0))  # target far aside, robot faces the east wall
    true = shot.buffers.depth[200:280, 250:390].astype(np.float64)
    read = shot.depth_mm[200:280, 250:390].astype(np.float64) / 1000.0
    ok = (read > 0) & np.isfinite(true)
    error = read[ok] - true[ok]
    sigma = depth_sigma(SENSOR, true[ok])
    assert ok.mean() > 0.95
    assert abs(float(np.mean(error))) < 0.002
    assert float(np.std(error / sigma)) == pytest.approx(1.0, abs=0.15)


def test_out_of_range_reads_zero(studio) -> None:
    shot = studio.shoot((studio.camera_x() + 2.0, 0.0))
    far = np.isfinite(shot.buffers.depth) & (shot.buffers.depth > SENSOR.max_range_m + 0.05)
    near = shot.buffers.depth < SENSOR.min_range_m - 0.05
    assert far.any()
    assert np.all(shot.depth_mm[far] == 0)
    assert np.all(shot.depth_mm[near] == 0)


def test_holes_at_depth_edges(studio) -> None:
    shot = studio.shoot((studio.camera_x() + 2.0, 0.0))
    person = shot.buffers.ids == 0
    edge = person ^ np.roll(person, 1, axis=1)
    inner = person & np.roll(person, 3, axis=1) & np.roll(person, -3, axis=1)
    assert (shot.depth_mm[edge] == 0).mean() > 0.3
    assert (shot.depth_mm[inner] == 0).mean() < 0.02


@pytest.mark.parametrize("place", [(2.0, 0.0, 180.0), (3.0, -0.9, 90.0), (1.6, -0.5, 0.0), (2.5, 0.0, 180.0)])
def test_truth_box_matches_rendered_pixels(studio, place) -> None:
    x, y, yaw = place
    shot = studio.shoot((studio.camera_x() + x, y), target_yaw_deg=yaw)
    assert shot.box is not None and shot.visible > 0.99
    assert shot.box.iou(mask_box(shot.buffers.ids == 0)) >= 0.9


def test_squatting_person_box(studio) -> None:
    shot = studio.shoot((studio.camera_x() + 2.5, 0.0), squat=1.0)
    standing = studio.shoot((studio.camera_x() + 2.5, 0.0))
    assert shot.box.iou(mask_box(shot.buffers.ids == 0)) >= 0.9
    assert shot.box.y > standing.box.y + 50   # the head came down


def test_occlusion_by_pillar(studio) -> None:
    """The hall pillar at (3, 0.6) hides a person right behind it, and half of one beside it."""
    hidden = studio.shoot((5.5, 1.1))
    assert hidden.visible < 0.2
    half = studio.shoot((5.5, 1.6))
    assert 0.2 < half.visible < 0.9
    assert half.box is not None   # the whole body's box, occluded part included
    assert half.box.w > mask_box(half.buffers.ids == 0).w * 1.2


def test_other_person_occludes(studio) -> None:
    shot = studio.shoot((studio.camera_x() + 3.5, 0.0), others=((studio.camera_x() + 1.8, 0.0, 90.0),))
    assert shot.visible < 0.6
    assert np.count_nonzero(shot.buffers.ids == 1) > 0


def test_target_outside_view_has_no_box(studio) -> None:
    shot = studio.shoot((-0.5, 2.5))   # behind and to the left of the camera
    assert shot.box is None and shot.visible == 0.0 and shot.distance is None
