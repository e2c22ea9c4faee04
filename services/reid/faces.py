"""Face detection (YuNet) and embedding (SFace) on RGB images.

Bus images are RGB; YuNet wants BGR, so detection runs on a converted copy. SFace was trained on
RGB input (OpenCV's own ``FaceRecognizerSF`` swaps BGR->RGB before the network), so the aligned
crop is cut from the RGB image and fed as is. On OpenCV 5 ``FaceRecognizerSF`` cannot load the
int8 SFace build (its new graph engine needs the input name), so the network is loaded with
``cv2.dnn.readNetFromONNX`` and fed through its ``data`` input.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from services.reid.alignment import ALIGNED_SIZE, align_face
from services.reid.models import ModelFiles

LOG = logging.getLogger(__name__)

EMBEDDING_DIM = 128
SFACE_INPUT = "data"
REGION_GRID = 32
"""YuNet's coarsest stride: a region's corners are put on this grid (:func:`detect_in`)."""


@dataclass(frozen=True)
class Face:
    """One detected face: box (x, y, w, h) in pixels, 5x2 landmarks, detector score."""

    box: tuple[float, float, float, float]
    landmarks: np.ndarray
    score: float

    @property
    def center(self) -> tuple[float, float]:
        x, y, w, h = self.box
        return (x + w / 2.0, y + h / 2.0)

    @property
    def area(self) -> float:
        return self.box[2] * self.box[3]

    def shifted(self, dx: float, dy: float) -> Face:
        """The same face in an image whose origin lies at (-dx, -dy) from this one's (a crop's face
        back in the whole frame)."""
        x, y, w, h = self.box
        return Face((x + dx, y + dy, w, h), self.landmarks + np.array([dx, dy], np.float32), self.score)


class FaceDetector:
    """YuNet face detector; the input size follows the image so any resolution works."""

    def __init__(self, files: ModelFiles, score_threshold: float, nms_threshold: float,
                 top_k: int) -> None:
        self._detector = cv2.FaceDetectorYN.create(
            str(files.detector), "", (320, 320), score_threshold, nms_threshold, top_k
        )
        self._input_size: tuple[int, int] = (320, 320)

    def detect(self, rgb: np.ndarray) -> list[Face]:
        """Faces in an HxWx3 uint8 RGB image, highest score first."""
        height, width = rgb.shape[:2]
        if (width, height) != self._input_size:
            self._detector.setInputSize((width, height))
            self._input_size = (width, height)
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        _, rows = self._detector.detect(bgr)
        if rows is None:
            return []
        faces = [
            Face(
                box=(float(r[0]), float(r[1]), float(r[2]), float(r[3])),
                landmarks=np.asarray(r[4:14], dtype=np.float32).reshape(5, 2),
                score=float(r[14]),
            )
            for r in rows
            if r[2] > 0 and r[3] > 0
        ]
        return sorted(faces, key=lambda face: -face.score)


class Detects(Protocol):
    def detect(self, rgb: np.ndarray) -> list[Face]: ...


def detect_in(detector: Detects, rgb: np.ndarray, region: tuple[int, int, int, int]) -> list[Face]:
    """Faces in the ``region`` (x0, y0, x1, y1) of an RGB image, in the whole image's coordinates.

    The crop is detected at its own size (YuNet follows the input), at a fraction of the whole
    frame's cost (the cost follows the pixel count). Its corners are widened to multiples of
    ``REGION_GRID`` pixels, so that the detector's grid of anchors lies where it lies on the whole
    frame: unaligned, the box of a 200-px face moved by up to 12 px with the crop's origin."""
    height, width = rgb.shape[:2]
    grid = REGION_GRID
    x0, y0 = max(0, region[0] // grid * grid), max(0, region[1] // grid * grid)
    x1, y1 = min(width, -(-region[2] // grid) * grid), min(height, -(-region[3] // grid) * grid)
    if x1 <= x0 or y1 <= y0:
        return []
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return detector.detect(rgb)
    crop = np.ascontiguousarray(rgb[y0:y1, x0:x1])
    return [face.shifted(float(x0), float(y0)) for face in detector.detect(crop)]


class FaceEmbedder:
    """SFace: an aligned face -> an L2-normalised 128-d embedding."""

    def __init__(self, files: ModelFiles) -> None:
        self._net = cv2.dnn.readNetFromONNX(str(files.recognizer))
        if self._net.empty():
            raise RuntimeError(f"OpenCV could not load the SFace model {files.recognizer}")

    def embed_aligned(self, aligned_rgb: np.ndarray) -> np.ndarray:
        """Embeddings of a 112x112x3 RGB crop, as a float32 (128,) unit vector."""
        blob = cv2.dnn.blobFromImage(
            aligned_rgb, 1.0, (ALIGNED_SIZE, ALIGNED_SIZE), (0.0, 0.0, 0.0), swapRB=False,
            crop=False,
        )
        self._net.setInput(blob, SFACE_INPUT)
        vector = np.asarray(self._net.forward(), dtype=np.float32).reshape(-1)
        norm = float(np.linalg.norm(vector))
        if vector.shape != (EMBEDDING_DIM,) or not np.isfinite(norm) or norm == 0.0:
            raise RuntimeError(f"SFace returned an unusable embedding (shape {vector.shape})")
        return vector / norm

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        """Align ``face`` in the RGB image and embed it."""
        return self.embed_aligned(align_face(rgb, face.landmarks))


class Embeds(Protocol):
    """An SFace runtime (``FaceEmbedder`` on cv2.dnn, ``services.reid.sface_openvino``)."""

    def embed_aligned(self, aligned_rgb: np.ndarray) -> np.ndarray: ...

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray: ...


class FaceModels:
    """The detector and embedder together, with a count of detector runs (for idle checks)."""

    def __init__(self, files: ModelFiles, score_threshold: float = 0.6,
                 nms_threshold: float = 0.3, top_k: int = 50, embedder: Embeds | None = None) -> None:
        self.files = files
        self.detector = FaceDetector(files, score_threshold, nms_threshold, top_k)
        self.embedder = embedder or FaceEmbedder(files)
        self.detections_run = 0
        self.embeddings_run = 0

    @property
    def recognizer_sha256(self) -> str:
        return self.files.recognizer_sha256

    def warm_up(self) -> None:
        """Run both networks once so the first real frame is not slowed by graph set-up."""
        blank = np.zeros((480, 640, 3), np.uint8)
        self.detector.detect(blank)
        self.embedder.embed_aligned(blank[:112, :112])

    def detect(self, rgb: np.ndarray) -> list[Face]:
        self.detections_run += 1
        return self.detector.detect(rgb)

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        self.embeddings_run += 1
        return self.embedder.embed(rgb, face)
