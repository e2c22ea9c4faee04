"""The target's face photo is found by YuNet at 1-3 m when facing the camera, never from behind."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.sim.facedetect import yunet_detector


def _faces(rgb: np.ndarray) -> np.ndarray:
    detector = yunet_detector(rgb.shape[1], rgb.shape[0])
    _, faces = detector.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return np.zeros((0, 15), np.float32) if faces is None else faces


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0])
def test_face_found_when_facing_camera(studio, distance: float) -> None:
    x = studio.camera_x() + distance
    shot = studio.shoot((x, 0.0), target_yaw_deg=180.0)
    faces = _faces(shot.rgb)
    assert len(faces) >= 1, f"no face at {distance} m"
    fx, fy, fw, fh = faces[0][:4]
    # The detection lies on the rendered head: its centre is a target pixel in the top of the box.
    cx, cy = int(fx + fw / 2), int(fy + fh / 2)
    assert shot.buffers.ids[cy, cx] == 0
    assert shot.box is not None and cy < shot.box.y + 0.35 * shot.box.h
    # Face size shrinks with distance like a real 15 cm wide face.
    expected_width = 575.0 * 0.15 / distance
    assert 0.6 * expected_width < fw < 1.6 * expected_width


@pytest.mark.parametrize("distance", [1.0, 2.0, 3.0])
def test_no_face_from_behind(studio, distance: float) -> None:
    shot = studio.shoot((studio.camera_x() + distance, 0.0), target_yaw_deg=0.0)
    assert shot.box is not None  # the person is there ...
    assert len(_faces(shot.rgb)) == 0  # ... but shows the back of the head


def test_lookalike_has_another_face(studio) -> None:
    """The person dressed like the target wears the other face photo, also detectable (so
    re-identification has a face to reject)."""
    assert studio.other.looks.face != studio.target.looks.face
    assert studio.other.looks.shirt == studio.target.looks.shirt
    for distance in (1.0, 2.0, 3.0):
        shot = studio.shoot((studio.camera_x() + distance, 0.0), lookalike_as_target=True)
        assert len(_faces(shot.rgb)) == 1


def test_half_turned_face_found_profile_not(studio) -> None:
    assert len(_faces(studio.shoot((studio.camera_x() + 2.0, 0.0), target_yaw_deg=135.0).rgb)) == 1
    assert len(_faces(studio.shoot((studio.camera_x() + 2.0, 0.0), target_yaw_deg=90.0).rgb)) == 0
