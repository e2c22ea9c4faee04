"""Real YuNet + SFace on real faces: the enrolled woman is recognised, the astronaut is not."""

from __future__ import annotations

import cv2
import numpy as np

from services.reid.alignment import SFACE_TEMPLATE, align_face, similarity_transform
from services.reid.faces import detect_in
from services.reid.gallery import Gallery
from services.reid.settings import ReidSettings
from tests.services.reid.conftest import enrol_from_images

SETTINGS = ReidSettings()
ENROL_FRAMES = 4


def _largest(models, rgb):
    faces = models.detect(rgb)
    return max(faces, key=lambda f: f.area) if faces else None


def test_a_face_is_found_in_almost_every_committed_frame(face_models, langer_frames) -> None:
    found = [_largest(face_models, rgb) for rgb in langer_frames]
    assert sum(face is not None for face in found) >= len(langer_frames) - 1
    for face in found:
        if face is not None:
            assert face.score >= SETTINGS.detector_score
            assert face.box[2] > 60  # the face fills most of the 360-px-high frame


def test_enrolled_person_matches_in_the_other_frames(face_models, langer_frames) -> None:
    gallery = enrol_from_images(face_models, langer_frames[:ENROL_FRAMES], SETTINGS)
    scores = []
    for rgb in langer_frames[ENROL_FRAMES:]:
        face = _largest(face_models, rgb)
        if face is not None:
            scores.append(gallery.similarity(face_models.embed(rgb, face)))
    assert len(scores) >= 10
    matched = np.mean(np.array(scores) >= SETTINGS.match_threshold)
    assert matched >= 0.95, f"only {matched:.0%} matched; scores {np.round(scores, 2)}"


def _astronaut_views(astronaut: np.ndarray) -> list[np.ndarray]:
    """The astronaut photo at several scales and mirrored: different views of one person."""
    views = [astronaut, cv2.flip(astronaut, 1)]
    for scale in (0.6, 0.8, 1.3):
        views.append(cv2.resize(astronaut, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))
    return views


def test_the_astronaut_never_matches_the_enrolled_woman(face_models, langer_frames,
                                                       astronaut) -> None:
    woman = enrol_from_images(face_models, langer_frames[:ENROL_FRAMES], SETTINGS)
    for view in _astronaut_views(astronaut):
        face = _largest(face_models, view)
        assert face is not None
        score = woman.similarity(face_models.embed(view, face))
        assert score < SETTINGS.match_threshold, f"astronaut scored {score:.2f} as the woman"


def test_the_woman_never_matches_the_enrolled_astronaut(face_models, langer_frames,
                                                       astronaut) -> None:
    views = _astronaut_views(astronaut)  # scaled/mirrored: no frame-to-frame continuity, so
    embeddings = [face_models.embed(v, _largest(face_models, v)) for v in views]  # embed each
    astronaut_gallery = Gallery("astronaut", np.stack(embeddings), face_models.files.recognizer_sha256)
    for rgb in langer_frames:
        face = _largest(face_models, rgb)
        if face is not None:
            score = astronaut_gallery.similarity(face_models.embed(rgb, face))
            assert score < SETTINGS.match_threshold, f"woman scored {score:.2f} as the astronaut"


def test_similarity_transform_recovers_a_known_transform() -> None:
    angle, scale, shift = np.deg2rad(17.0), 1.7, np.array([12.5, -4.0])
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    src = np.random.default_rng(3).uniform(0, 200, size=(5, 2))
    dst = src @ (scale * rotation).T + shift
    matrix = similarity_transform(src, dst)
    np.testing.assert_allclose(matrix[:, :2], scale * rotation, atol=1e-9)
    np.testing.assert_allclose(matrix[:, 2], shift, atol=1e-9)


def test_alignment_puts_the_detected_landmarks_on_the_template(face_models, astronaut) -> None:
    face = _largest(face_models, astronaut)
    matrix = similarity_transform(face.landmarks, SFACE_TEMPLATE)
    mapped = face.landmarks @ matrix[:, :2].T + matrix[:, 2]
    assert np.abs(mapped - SFACE_TEMPLATE).max() < 8.0  # 5 points, 4 dof: small residual only
    aligned = align_face(astronaut, face.landmarks)
    assert aligned.shape == (112, 112, 3) and aligned.dtype == np.uint8
    assert aligned.mean() > 40  # a face, not the black border


def test_embeddings_are_unit_vectors_and_deterministic(face_models, astronaut) -> None:
    face = _largest(face_models, astronaut)
    first = face_models.embed(astronaut, face)
    second = face_models.embed(astronaut.copy(), face)
    assert first.shape == (128,) and first.dtype == np.float32
    assert abs(float(np.linalg.norm(first)) - 1.0) < 1e-5
    np.testing.assert_array_equal(first, second)


def test_a_face_found_in_a_region_is_the_one_found_in_the_whole_frame(face_models, langer_frames) -> None:
    # the photo on a larger grey canvas, as a person in a camera frame; the region around her face
    photo = langer_frames[5]
    canvas = np.full((photo.shape[0] + 200, photo.shape[1] + 300, 3), 90, np.uint8)
    canvas[120:120 + photo.shape[0], 170:170 + photo.shape[1]] = photo
    whole = _largest(face_models, canvas)
    assert whole is not None
    x, y, w, h = whole.box
    region = (int(x - w), int(y - h / 2), int(x + 2 * w), int(y + 1.5 * h))
    found = detect_in(face_models, canvas, region)
    assert len(found) == 1
    (face,) = found
    assert np.allclose(face.box, whole.box, atol=1.0) and np.allclose(face.landmarks, whole.landmarks, atol=1.0)
    same = float(face_models.embed(canvas, face) @ face_models.embed(canvas, whole))
    assert same > 0.99, same   # the same embedding: the check is as sure on the region as on the frame
    assert detect_in(face_models, canvas, (0, 0, int(x - w / 2), canvas.shape[0])) == []   # beside her: none
