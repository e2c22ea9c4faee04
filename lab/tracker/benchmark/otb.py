"""OTB sequences and the OTB-style accuracy measures."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

# (id, sequence folder, ground-truth file)
DEFAULT_TARGETS = (
    ("Jogging-1", "Jogging", "groundtruth_rect_1.txt"),
    ("Jogging-2", "Jogging", "groundtruth_rect_2.txt"),
    ("Crossing", "Crossing", "groundtruth_rect.txt"),
    ("Human3", "Human3", "groundtruth_rect.txt"),
    ("Girl", "Girl", "groundtruth_rect.txt"),
)
IOU_THRESHOLDS = np.linspace(0.0, 1.0, 21)  # 0, 0.05, ..., 1
PRECISION_PX = 20.0


@dataclass(frozen=True)
class Target:
    """One tracked target: decoded RGB frames and 0-based (x, y, w, h) ground truth."""

    name: str
    frames_rgb: list[np.ndarray]
    truth: np.ndarray  # (N, 4) 0-based x, y, w, h


def read_truth(path: Path) -> np.ndarray:
    """OTB ground truth: one 1-based ``x,y,w,h`` line a frame -> 0-based (N, 4) float array."""
    rows = [[float(v) for v in re.split(r"[,\s]+", line.strip())]
            for line in path.read_text().splitlines() if line.strip()]
    truth = np.array(rows, dtype=np.float64)
    truth[:, :2] -= 1.0
    return truth


def load_target(otb_root: Path, name: str, folder: str, truth_file: str) -> Target:
    """Decode the frames of a target (as many as there are ground-truth lines) to RGB."""
    truth = read_truth(otb_root / folder / truth_file)
    files = sorted((otb_root / folder / "img").glob("*.jpg"))[: len(truth)]
    if len(files) < len(truth):
        raise FileNotFoundError(f"{folder}: {len(files)} frames for {len(truth)} ground-truth boxes")
    frames = []
    for f in files:
        bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if bgr is None:
            raise OSError(f"cannot decode {f}")
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return Target(name, frames, truth)


def iou(boxes: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame intersection over union of (N, 4) x, y, w, h boxes."""
    x1 = np.maximum(boxes[:, 0], truth[:, 0])
    y1 = np.maximum(boxes[:, 1], truth[:, 1])
    x2 = np.minimum(boxes[:, 0] + boxes[:, 2], truth[:, 0] + truth[:, 2])
    y2 = np.minimum(boxes[:, 1] + boxes[:, 3], truth[:, 1] + truth[:, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    union = boxes[:, 2] * boxes[:, 3] + truth[:, 2] * truth[:, 3] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def centre_error(boxes: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-frame distance (pixels) between box centres."""
    return np.hypot(boxes[:, 0] + boxes[:, 2] / 2 - truth[:, 0] - truth[:, 2] / 2,
                    boxes[:, 1] + boxes[:, 3] / 2 - truth[:, 1] - truth[:, 3] / 2)


def success_curve(overlaps: np.ndarray) -> np.ndarray:
    """Fraction of frames with IoU > threshold for each of ``IOU_THRESHOLDS``."""
    return np.array([np.mean(overlaps > t) for t in IOU_THRESHOLDS])
