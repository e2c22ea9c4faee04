"""Tracking-benchmark folders as camera sources: OTB (RGB only) and Princeton PTB (RGB-D).

OTB layout: ``img/0001.jpg ...`` and ``groundtruth_rect*.txt`` (one ``x,y,w,h`` row per image,
1-based MATLAB pixels, separated by commas or whitespace). Frames carry no depth and no
calibration, so the nominal pinhole of ``frames.nominal_intrinsics`` is used.

PTB layout: ``rgb/r-<timestamp>-<n>.png``, ``depth/d-<timestamp>-<n>.png``, ``frames.json`` whose
``K`` is the 3×3 colour camera matrix, and ground truth ``<folder>.txt`` with ``x,y,w,h,...``
rows (a row of ``NaN`` where the target is absent). Colour and depth are paired by ``<n>``. PTB
depth PNGs store millimetres rotated left by 3 bits (the SUN3D/PTB toolbox convention); they are
rotated back here. PTB boxes are used as 0-based pixels, as the benchmark's own loaders do.

Neither layout has per-frame timestamps usable as a clock, so frames are spaced at a nominal
30 Hz (``NOMINAL_DATASET_HZ``); the camera's ``--rate`` overrides it.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from services.camera.frames import (
    FrameTruth,
    SourceError,
    SourceFrame,
    box_from_one_based,
    nominal_intrinsics,
    parse_box_rows,
    read_depth16,
    read_rgb,
)
from shared.schemas import Box, CameraIntrinsics

NOMINAL_DATASET_HZ = 30.0
_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
_PTB_NAME = re.compile(r"^[rd]-(\d+)-(\d+)\.(png|jpg)$")


def _frame_time_ns(index: int) -> int:
    return round(index * 1e9 / NOMINAL_DATASET_HZ)


def _require_dir(path: Path, what: str) -> Path:
    if not path.is_dir():
        raise SourceError(path, None, f"{what} folder not found")
    return path


class OtbSource:
    """Frames of one OTB sequence folder, with ground truth where the file has a row."""

    live = False

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.name = f"otb:{self.folder}"
        img_dir = _require_dir(self.folder / "img", "OTB img")
        self.images = sorted(p for p in img_dir.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
        if not self.images:
            raise SourceError(img_dir, None, "no images")
        self.truth_file = self._find_truth()
        self.truth_rows = parse_box_rows(self.truth_file, 4) if self.truth_file else []

    def _find_truth(self) -> Path | None:
        exact = self.folder / "groundtruth_rect.txt"
        if exact.is_file():
            return exact
        candidates = sorted(self.folder.glob("groundtruth_rect*.txt"))
        return candidates[0] if candidates else None

    def _truth(self, index: int) -> FrameTruth | None:
        if index >= len(self.truth_rows):
            return None
        row = self.truth_rows[index]
        return FrameTruth(None if row is None else box_from_one_based(*row[:4]))

    def __iter__(self) -> Iterator[SourceFrame]:
        intrinsics: CameraIntrinsics | None = None
        for index, path in enumerate(self.images):
            rgb = read_rgb(path, index)
            if intrinsics is None:
                intrinsics = nominal_intrinsics(rgb.shape[1], rgb.shape[0])
            elif rgb.shape[:2] != (intrinsics.height, intrinsics.width):
                raise SourceError(path, index, f"size {rgb.shape[1]}x{rgb.shape[0]} differs from the first frame")
            yield SourceFrame(index, _frame_time_ns(index), rgb, None, intrinsics, self._truth(index))

    def close(self) -> None:
        """Nothing to release: files are opened per frame."""


def ptb_depth_to_mm(raw: np.ndarray) -> np.ndarray:
    """Undo PTB's storage rotation: millimetres = raw rotated right by 3 bits (uint16)."""
    return (raw >> np.uint16(3)) | (raw << np.uint16(13))


def ptb_depth_from_mm(depth_mm: np.ndarray) -> np.ndarray:
    """The PTB storage form of millimetre depth (inverse of ``ptb_depth_to_mm``)."""
    return (depth_mm << np.uint16(3)) | (depth_mm >> np.uint16(13))


def _indexed(folder: Path) -> dict[int, Path]:
    files: dict[int, Path] = {}
    for path in folder.iterdir():
        match = _PTB_NAME.match(path.name)
        if match:
            files[int(match.group(2))] = path
    return files


def _ptb_camera_matrix(path: Path) -> tuple[float, float, float, float]:
    try:
        meta = json.loads(path.read_text())
        k = meta["K"]
        return float(k[0][0]), float(k[1][1]), float(k[0][2]), float(k[1][2])
    except FileNotFoundError:
        raise SourceError(path, None, "frames.json not found") from None
    except (json.JSONDecodeError, KeyError, IndexError, TypeError, ValueError) as error:
        raise SourceError(path, None, f"no usable 3x3 'K' camera matrix ({error})") from None


class PtbSource:
    """Frames of one Princeton RGB-D Tracking Benchmark sequence folder."""

    live = False

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.name = f"ptb:{self.folder}"
        rgb = _indexed(_require_dir(self.folder / "rgb", "PTB rgb"))
        depth = _indexed(_require_dir(self.folder / "depth", "PTB depth"))
        numbers = sorted(set(rgb) & set(depth))
        if not numbers:
            raise SourceError(self.folder, None, "no colour/depth pairs (rgb/r-<ts>-<n>.png, depth/d-<ts>-<n>.png)")
        self.pairs = [(rgb[n], depth[n]) for n in numbers]
        self.camera = _ptb_camera_matrix(self.folder / "frames.json")
        truth_file = self.folder / f"{self.folder.name}.txt"
        self.truth_rows = parse_box_rows(truth_file, 5) if truth_file.is_file() else []

    def _truth(self, index: int) -> FrameTruth | None:
        if index >= len(self.truth_rows):
            return None
        row = self.truth_rows[index]
        if row is None or not (row[2] > 0 and row[3] > 0):
            return FrameTruth(None)
        return FrameTruth(Box(x=row[0], y=row[1], w=row[2], h=row[3]))

    def __iter__(self) -> Iterator[SourceFrame]:
        fx, fy, cx, cy = self.camera
        intrinsics: CameraIntrinsics | None = None
        for index, (rgb_path, depth_path) in enumerate(self.pairs):
            rgb = read_rgb(rgb_path, index)
            depth = ptb_depth_to_mm(read_depth16(depth_path, index))
            if depth.shape != rgb.shape[:2]:
                raise SourceError(depth_path, index, f"depth {depth.shape} and colour {rgb.shape[:2]} sizes differ")
            if intrinsics is None:
                intrinsics = CameraIntrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=rgb.shape[1], height=rgb.shape[0])
            elif rgb.shape[:2] != (intrinsics.height, intrinsics.width):
                raise SourceError(rgb_path, index, "size differs from the first frame")
            yield SourceFrame(index, _frame_time_ns(index), rgb, depth, intrinsics, self._truth(index))

    def close(self) -> None:
        """Nothing to release: files are opened per frame."""
