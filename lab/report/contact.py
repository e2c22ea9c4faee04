"""Contact sheet: frames of the run with the tracked box, the centre circle coloured by the
credibility state PL (green 0 = credible, orange 1 = not credible, red 2 = lost), the true
target box (thin white) and the command that followed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from shared.schemas import GroundTruth, RGBDFrame, TargetTrack, VelocityCommand

PL_COLOURS_RGB = {0: (40, 200, 60), 1: (255, 150, 0), 2: (230, 30, 30)}
TILE_W, TILE_H = 320, 240


def pick_stamps(stamps: Sequence[int], count: int) -> list[int]:
    """``count`` stamps spread evenly over the run (all of them if there are fewer)."""
    if len(stamps) <= count:
        return list(stamps)
    index = np.linspace(0, len(stamps) - 1, count).round().astype(int)
    return [stamps[i] for i in index]


def annotate(frame: RGBDFrame, track: TargetTrack | None, truth: GroundTruth | None,
             command: VelocityCommand | None, t_s: float) -> np.ndarray:
    """One annotated RGB tile."""
    image = np.ascontiguousarray(frame.rgb).copy()
    scale = max(1, round(image.shape[1] / 640))
    if truth is not None and truth.target_box is not None:
        b = truth.target_box
        cv2.rectangle(image, (int(b.x), int(b.y)), (int(b.x + b.w), int(b.y + b.h)), (255, 255, 255), scale)
    if track is not None:
        colour = PL_COLOURS_RGB[track.pl]
        b = track.box
        cv2.rectangle(image, (int(b.x), int(b.y)), (int(b.x + b.w), int(b.y + b.h)), colour, 2 * scale)
        centre = (int(track.center[0]), int(track.center[1]))
        cv2.circle(image, centre, 9 * scale, colour, -1)
        cv2.circle(image, centre, 9 * scale, (0, 0, 0), scale)
    tile = cv2.resize(image, (TILE_W, TILE_H), interpolation=cv2.INTER_AREA)
    lines = [f"t={t_s:.1f}s"
             + (f"  PL={track.pl}  PSR={track.psr:.1f}/{track.psr_aver:.1f}" if track else "  no track")]
    if track is not None:
        lines.append(f"depth={track.depth_m:.2f}m"
                     + (f"  cmd v={command.linear:.2f} w={command.angular:.2f}" if command else ""))
    if command is not None:
        lines.append(command.reason)
    for i, text in enumerate(lines):
        y = 14 + 14 * i
        cv2.putText(tile, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(tile, text, (4, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return tile


def contact_sheet(tiles: Sequence[np.ndarray], columns: int = 4) -> np.ndarray:
    """Tiles (RGB, equal size) in a grid, row-major."""
    if not tiles:
        raise ValueError("no frames for the contact sheet")
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * TILE_H, columns * TILE_W, 3), 32, dtype=np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * TILE_H:(r + 1) * TILE_H, c * TILE_W:(c + 1) * TILE_W] = tile
    return sheet


def write_png(path: Path, rgb: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path
