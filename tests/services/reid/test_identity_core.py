"""The identity check inside the re-id core: it detects in the box's head band only, puts the faces
back in the frame's coordinates, and embeds only the faces its verdict needs (issue 18's cost)."""

from __future__ import annotations

import numpy as np

from services.reid.core import ReidCore
from services.reid.faces import EMBEDDING_DIM, REGION_GRID, Face
from services.reid.gallery import Gallery
from services.reid.identity import IdentitySettings
from services.reid.settings import ReidSettings
from shared.schemas import Box, TargetTrack
from tests.services.reid.conftest import make_frame

UNIT = np.eye(EMBEDDING_DIM, dtype=np.float32)
BOX = Box(x=200.0, y=150.0, w=120.0, h=240.0)
HERS = (245.0, 110.0, 30.0, 36.0)      # her face at the box's top, in frame coordinates
BESIDE = (350.0, 120.0, 30.0, 36.0)    # a second face beside the box (in the band's widening)


class CropFaces:
    """Finds the faces it is told of (frame coordinates) that lie wholly in the image it is given,
    knowing where that image was cut from; records the images' sizes and the embeddings run."""

    recognizer_sha256 = "fake"

    def __init__(self, faces: dict[tuple[float, float, float, float], np.ndarray]) -> None:
        self.faces = faces
        self.origin = (0, 0)
        self.sizes: list[tuple[int, int]] = []
        self.embedded: list[tuple[float, float, float, float]] = []

    def warm_up(self) -> None:
        pass

    def detect(self, rgb: np.ndarray) -> list[Face]:
        self.sizes.append((rgb.shape[1], rgb.shape[0]))
        ox, oy = self.origin
        inside = [(x - ox, y - oy, w, h) for x, y, w, h in self.faces
                  if ox <= x and x + w <= ox + rgb.shape[1] and oy <= y and y + h <= oy + rgb.shape[0]]
        return [Face(b, np.array([[b[0] + 8, b[1] + 12], [b[0] + 22, b[1] + 12], [b[0] + 15, b[1] + 20],
                                  [b[0] + 9, b[1] + 28], [b[0] + 21, b[1] + 28]], np.float32), 0.9) for b in inside]

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        self.embedded.append(face.box)
        return self.faces[face.box]


def check(faces: CropFaces, identity: IdentitySettings) -> tuple[str | None, float]:
    settings = ReidSettings(identity=identity, enrol_on_start=False)
    core = ReidCore(settings, faces, Gallery("her", UNIT[:2], "fake"))
    region = core.idle.identity.region((BOX.x, BOX.y, BOX.w, BOX.h), 640, 480)
    assert region is not None
    faces.origin = (0, 0) if identity.whole_frame else (
        region[0] // REGION_GRID * REGION_GRID, region[1] // REGION_GRID * REGION_GRID)
    core.on_track(TargetTrack(stamp_ns=1, seq=1, frame_seq=1, track_id=3, box=BOX, center=BOX.center, depth_m=2.0,
                              psr=9.0, psr_aver=9.0, pl=0, learned=True, latency_ms=1.0), 10.0)
    result = core.on_frame(make_frame(np.zeros((480, 640, 3), np.uint8), 1), 10.0)
    verdict = result.identity
    return (None, 0.0) if verdict is None else (verdict.verdict, verdict.similarity)


def test_the_check_detects_in_the_head_band_and_embeds_her_face_alone() -> None:
    faces = CropFaces({HERS: UNIT[0], BESIDE: UNIT[5]})
    assert check(faces, IdentitySettings()) == ("confirmed", 1.0)
    (size,) = faces.sizes
    assert size[0] < 640 and size[1] < 480 and size[0] % REGION_GRID == 0 and size[1] % REGION_GRID == 0
    assert faces.embedded == [HERS]          # the face beside hers was seen (the rate goes up), not embedded


def test_a_stranger_on_the_box_is_caught_and_her_face_beside_it_makes_it_a_mismatch() -> None:
    faces = CropFaces({HERS: UNIT[7], BESIDE: UNIT[0]})
    assert check(faces, IdentitySettings()) == ("mismatch", 0.0)
    assert sorted(faces.embedded) == sorted([HERS, BESIDE])


def test_the_whole_frame_when_asked() -> None:
    faces = CropFaces({HERS: UNIT[0]})
    assert check(faces, IdentitySettings(whole_frame=True)) == ("confirmed", 1.0)
    assert faces.sizes == [(640, 480)]
