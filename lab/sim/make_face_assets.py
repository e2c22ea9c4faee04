"""One-off tool: crop the simulator's face photos into ``assets/faces/`` (run once, commit output).

The simulator never reads skimage or the video at runtime; it loads the committed crops. Each crop
is centred on the face YuNet finds, widened to take in the hairline and chin, and resized to the
aspect ratio of the front of a simulated head (``FACE_ASSET_SIZE``).

    python -m lab.sim.make_face_assets --video ../shared/data/faces/WolfgangLanger_Pexels.mp4
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import cv2
import numpy as np

from services.sim.facedetect import yunet_detector

FACE_ASSET_SIZE = (112, 160)
"""(width, height) in pixels of a committed face crop; width/height = head width/height (0.7)."""
ASSETS = Path(__file__).resolve().parents[2] / "services" / "sim" / "assets" / "faces"
VIDEO_FRAME = 240
"""Frame of the Pexels video with a frontal, neutral face."""

log = logging.getLogger("sim.faces")


def crop_face(image_bgr: np.ndarray, widen: float = 1.3) -> np.ndarray:
    """Crop the most confident face of ``image_bgr`` to ``FACE_ASSET_SIZE`` (BGR)."""
    detector = yunet_detector(image_bgr.shape[1], image_bgr.shape[0])
    _, faces = detector.detect(image_bgr)
    if faces is None or len(faces) == 0:
        raise ValueError("no face found in the source image")
    x, y, w, h = faces[int(np.argmax(faces[:, -1]))][:4]
    aspect = FACE_ASSET_SIZE[0] / FACE_ASSET_SIZE[1]
    crop_w = w * widen
    crop_h = crop_w / aspect
    cx, cy = x + w / 2.0, y + h / 2.0 - 0.12 * h
    x0, y0 = int(round(cx - crop_w / 2)), int(round(cy - crop_h / 2))
    x1, y1 = int(round(cx + crop_w / 2)), int(round(cy + crop_h / 2))
    padded = cv2.copyMakeBorder(image_bgr, 200, 200, 200, 200, cv2.BORDER_REPLICATE)
    crop = padded[y0 + 200:y1 + 200, x0 + 200:x1 + 200]
    return cv2.resize(crop, FACE_ASSET_SIZE, interpolation=cv2.INTER_AREA)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="make_face_assets", description=__doc__)
    parser.add_argument("--video", type=Path, required=True, help="WolfgangLanger_Pexels.mp4")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    from skimage.data import astronaut  # build-time only: never imported by the simulator

    ASSETS.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(ASSETS / "astronaut.png"), crop_face(cv2.cvtColor(astronaut(), cv2.COLOR_RGB2BGR)))
    capture = cv2.VideoCapture(str(args.video))
    capture.set(cv2.CAP_PROP_POS_FRAMES, VIDEO_FRAME)
    ok, frame = capture.read()
    if not ok:
        log.error("cannot read frame %d of %s", VIDEO_FRAME, args.video)
        return 1
    cv2.imwrite(str(ASSETS / "pexels_langer.png"), crop_face(frame))
    log.info("wrote face crops to %s", ASSETS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
