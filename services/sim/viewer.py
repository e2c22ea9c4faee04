"""Let a person watch what the camera saw: a contact sheet PNG or an MP4 video.

Each tile shows the colour image with the ground-truth target box (green; yellow when partly
hidden) and, beside it, the depth image in false colour (black = no reading).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from shared.schemas import GroundTruth, RGBDFrame


def depth_colour(depth_mm: np.ndarray, max_mm: float = 4500.0) -> np.ndarray:
    """uint16 depth -> BGR false colour, holes black."""
    scaled = np.clip(depth_mm.astype(np.float32) * (255.0 / max_mm), 0, 255).astype(np.uint8)
    coloured = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    coloured[depth_mm == 0] = 0
    return coloured


def annotated(frame: RGBDFrame, truth: GroundTruth | None, with_depth: bool = True) -> np.ndarray:
    """BGR picture of one frame (colour | depth) with the truth overlaid."""
    bgr = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
    if truth is not None:
        if truth.target_box is not None:
            b = truth.target_box
            colour = (0, 220, 0) if truth.visible_fraction > 0.9 else (0, 220, 255)
            cv2.rectangle(bgr, (int(b.x), int(b.y)), (int(b.x + b.w), int(b.y + b.h)), colour, 2)
        distance = "-" if truth.target_distance_m is None else f"{truth.target_distance_m:.2f} m"
        label = f"#{truth.frame_seq} t={frame.stamp_ns / 1e9:5.2f}s vis={truth.visible_fraction:.2f} d={distance}"
        cv2.rectangle(bgr, (0, 0), (12 + 9 * len(label), 28), (0, 0, 0), -1)
        cv2.putText(bgr, label, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    if with_depth and frame.depth is not None:
        return np.hstack([bgr, depth_colour(frame.depth)])
    return bgr


class ContactSheet:
    """Collects every ``every``-th frame and writes a grid PNG."""

    def __init__(self, path: Path, every: int = 30, columns: int = 4, tile_width: int = 480) -> None:
        self.path, self.every, self.columns, self.tile_width = Path(path), every, columns, tile_width
        self.tiles: list[np.ndarray] = []

    def add(self, frame: RGBDFrame, truth: GroundTruth | None) -> None:
        if frame.seq % self.every:
            return
        tile = annotated(frame, truth)
        scale = self.tile_width / tile.shape[1]
        self.tiles.append(cv2.resize(tile, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA))

    def write(self) -> None:
        if not self.tiles:
            raise ValueError("no frames were added to the contact sheet")
        h, w = self.tiles[0].shape[:2]
        rows = -(-len(self.tiles) // self.columns)
        sheet = np.zeros((rows * h, self.columns * w, 3), np.uint8)
        for i, tile in enumerate(self.tiles):
            r, c = divmod(i, self.columns)
            sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = tile
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(self.path), sheet):
            raise OSError(f"cannot write {self.path}")


class Video:
    """MP4 (mp4v) of colour | depth with the truth overlaid."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = Path(path), fps
        self.writer: cv2.VideoWriter | None = None

    def add(self, frame: RGBDFrame, truth: GroundTruth | None) -> None:
        picture = annotated(frame, truth)
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fourcc = cv2.VideoWriter.fourcc(*"mp4v")
            self.writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (picture.shape[1], picture.shape[0]))
            if not self.writer.isOpened():
                raise OSError(f"cannot open video writer for {self.path}")
        self.writer.write(picture)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
