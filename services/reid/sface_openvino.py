"""SFace run by OpenVINO instead of ``cv2.dnn`` (face models ``yunet-sface-openvino``).

The same ONNX file (so the same ``recognizer_sha256``: galleries carry over), the same alignment
and input blob; only the runtime differs. OpenCV 5's ``cv2.dnn`` runs the int8 block-quantised
SFace in ~31 ms of CPU a face on this box, OpenVINO in ~10 ms (one thread), with embeddings at
cosine >= 0.999 to OpenCV's (``tests/services/reid/test_face_pipelines.py``). Needs the
``openvino`` package (the pyproject extra the body embedding uses).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from services.reid.alignment import ALIGNED_SIZE, align_face
from services.reid.faces import EMBEDDING_DIM, Face
from services.reid.models import ModelFileError, ModelFiles


class OpenVinoFaceEmbedder:
    """SFace on OpenVINO: an aligned face -> an L2-normalised 128-d embedding."""

    def __init__(self, files: ModelFiles, threads: int = 1) -> None:
        try:
            import openvino  # type: ignore[import-untyped]  # noqa: PLC0415 - lazy: the extra is optional
        except ImportError as exc:
            raise ModelFileError("face models yunet-sface-openvino need the openvino package "
                                 "(pip install 'humanfollow[openvino]')") from exc
        core = openvino.Core()
        self._model: Any = core.compile_model(core.read_model(str(files.recognizer)), "CPU",
                                              {"INFERENCE_NUM_THREADS": threads})
        self._request: Any = self._model.create_infer_request()

    def embed_aligned(self, aligned_rgb: np.ndarray) -> np.ndarray:
        """Embedding of a 112x112x3 RGB crop, as a float32 (128,) unit vector (the blob as OpenCV's)."""
        blob = cv2.dnn.blobFromImage(aligned_rgb, 1.0, (ALIGNED_SIZE, ALIGNED_SIZE), (0.0, 0.0, 0.0),
                                     swapRB=False, crop=False)
        outputs = self._request.infer({0: blob})
        vector = np.asarray(outputs[self._model.outputs[0]], dtype=np.float32).reshape(-1)
        norm = float(np.linalg.norm(vector))
        if vector.shape != (EMBEDDING_DIM,) or not np.isfinite(norm) or norm == 0.0:
            raise RuntimeError(f"SFace (OpenVINO) returned an unusable embedding (shape {vector.shape})")
        return vector / norm

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        return self.embed_aligned(align_face(rgb, face.landmarks))
