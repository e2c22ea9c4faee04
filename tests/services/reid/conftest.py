"""Shared fixtures: the real face models, the committed Pexels frames, the astronaut."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest

from services.reid.enrol import Enrolment, EnrolStatus
from services.reid.faces import FaceModels
from services.reid.gallery import Gallery
from services.reid.models import locate_models
from services.reid.settings import ReidSettings
from shared.schemas import CameraIntrinsics, RGBDFrame

FACES_DIR = Path(__file__).resolve().parents[2] / "data" / "faces"


@pytest.fixture(scope="session")
def face_models() -> FaceModels:
    return FaceModels(locate_models())


@pytest.fixture(scope="session")
def langer_frames() -> list[np.ndarray]:
    """The 16 committed frames of the Pexels video, RGB, in video order."""
    paths = sorted(FACES_DIR.glob("langer_*.jpg"))
    assert len(paths) >= 12, f"test frames missing from {FACES_DIR}"
    return [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in paths]


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    data = pytest.importorskip("skimage.data", reason="scikit-image is a test dependency")
    return np.ascontiguousarray(data.astronaut())


def enrol_from_images(models: FaceModels, images: Sequence[np.ndarray],
                      settings: ReidSettings, person_id: str = "test") -> Gallery:
    """Run the real enrolment over ``images`` (one detection each) and return its gallery."""
    samples = len(images)
    enrol_settings = ReidSettings.model_validate(
        settings.model_dump() | {"enrol_samples": samples,
                                 "enrol_min_samples": min(samples, settings.enrol_min_samples)})
    enrolment = Enrolment(enrol_settings, 0.0)
    status = EnrolStatus.COLLECTING
    for index, rgb in enumerate(images):
        faces = models.detect(rgb)
        status = enrolment.update(faces, lambda face, rgb=rgb: models.embed(rgb, face),
                                  (rgb.shape[1], rgb.shape[0]), None, float(index) * 0.1)
    assert status is EnrolStatus.DONE, f"enrolment did not complete: {status} {enrolment.reason}"
    return Gallery(person_id, enrolment.embeddings(), models.files.recognizer_sha256)


def make_frame(rgb: np.ndarray, seq: int, depth: np.ndarray | None = None,
               stamp_ns: int | None = None) -> RGBDFrame:
    height, width = rgb.shape[:2]
    intrinsics = CameraIntrinsics(fx=525.0, fy=525.0, cx=width / 2.0, cy=height / 2.0,
                                  width=width, height=height)
    return RGBDFrame(stamp_ns=seq * 100_000_000 if stamp_ns is None else stamp_ns, seq=seq,
                     intrinsics=intrinsics, rgb=np.ascontiguousarray(rgb), depth=depth)
