"""What every camera source yields, and the helpers the file-based sources share.

A source is an iterator of ``SourceFrame``: colour as H×W×3 uint8 RGB, depth as H×W uint16 in
units of ``intrinsics.depth_scale`` (millimetres for every source but a recording made with
another scale; None for RGB-only sources), the colour camera's intrinsics, the capture time in
the source's own clock and, for datasets, the ground truth of that frame. Sources do no I/O other
than reading their input; the bus adapter (``services.camera.service``) paces and publishes.

A damaged input (missing, truncated or undecodable file, unreadable bag record) raises
``SourceError`` naming the file and the frame, after every good frame before it was yielded.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from shared.schemas import Box, CameraIntrinsics

NOMINAL_HFOV_DEG = 60.0
"""Horizontal field of view assumed for sources that carry no calibration (OTB, webcams)."""


class SourceError(RuntimeError):
    """A source could not deliver a frame: names the file (or device) and the frame index."""

    def __init__(self, where: str | Path, frame: int | None, reason: str) -> None:
        self.where = str(where)
        self.frame = frame
        self.reason = reason
        at = f" frame {frame}" if frame is not None else ""
        super().__init__(f"{self.where}:{at}: {reason}" if at else f"{self.where}: {reason}")


@dataclass(frozen=True)
class FrameTruth:
    """Ground truth of one dataset frame: the target box (0-based pixels) or None if absent."""

    target_box: Box | None


@dataclass(frozen=True)
class SourceFrame:
    """One frame as read from a source, ready to become an ``RGBDFrame``."""

    index: int
    """0-based position of the frame in the source."""
    time_ns: int
    """Capture time in the source's clock (dataset: index / nominal rate); used for pacing."""
    rgb: np.ndarray
    depth: np.ndarray | None
    intrinsics: CameraIntrinsics
    truth: FrameTruth | None = None
    """None when the source has no ground truth for this frame."""


class FrameSource(Protocol):
    """The interface every source implements (a context manager yielding ``SourceFrame``)."""

    name: str
    """Human-readable description used in logs, e.g. ``otb:/data/Girl``."""
    live: bool
    """True for devices (webcam, RTSP, RealSense): frames come at the device's pace, no sleeping."""

    def __iter__(self) -> Iterator[SourceFrame]: ...

    def close(self) -> None: ...


def nominal_intrinsics(width: int, height: int, hfov_deg: float = NOMINAL_HFOV_DEG) -> CameraIntrinsics:
    """Pinhole intrinsics for an uncalibrated camera: square pixels, principal point at the centre.

    ``fx = fy = (width / 2) / tan(hfov / 2)``, ``cx = width / 2``, ``cy = height / 2``.
    """
    focal = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return CameraIntrinsics(fx=focal, fy=focal, cx=width / 2.0, cy=height / 2.0, width=width, height=height)


def _read_bytes(path: Path, frame: int) -> bytes:
    try:
        return path.read_bytes()
    except OSError as error:
        raise SourceError(path, frame, f"cannot read image: {error.strerror or error}") from None


def _check_complete(data: bytes, path: Path, frame: int) -> None:
    """Reject truncated JPEG/PNG files that a decoder would otherwise half-decode silently."""
    if data[:2] == b"\xff\xd8":
        if b"\xff\xd9" not in data[-64:].rstrip(b"\x00"):
            raise SourceError(path, frame, "truncated JPEG (no end-of-image marker)")
    elif data[:8] == b"\x89PNG\r\n\x1a\n":  # noqa: SIM102 - kept parallel to the JPEG branch above
        if b"IEND" not in data[-16:]:
            raise SourceError(path, frame, "truncated PNG (no IEND chunk)")


def read_rgb(path: Path, frame: int) -> np.ndarray:
    """Read a colour image file as contiguous H×W×3 uint8 RGB."""
    data = _read_bytes(path, frame)
    _check_complete(data, path, frame)
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None or bgr.ndim != 3:
        raise SourceError(path, frame, "not a decodable colour image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_depth16(path: Path, frame: int) -> np.ndarray:
    """Read a 16-bit single-channel PNG exactly as stored (no scaling)."""
    data = _read_bytes(path, frame)
    _check_complete(data, path, frame)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise SourceError(path, frame, "not a decodable depth image")
    if image.dtype != np.uint16 or image.ndim != 2:
        raise SourceError(path, frame, f"depth must be 16-bit single channel, got {image.dtype} {image.shape}")
    return image


def parse_box_rows(path: Path, columns: int) -> list[tuple[float, ...] | None]:
    """Rows of ``columns`` numbers split on commas/whitespace; a NaN row (target absent) is None."""
    rows: list[tuple[float, ...] | None] = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        fields = [f for f in line.replace(",", " ").split() if f]
        if not fields:
            continue
        try:
            values = tuple(float(f) for f in fields[:columns])
        except ValueError:
            raise SourceError(path, None, f"line {line_no}: not numeric: {line.strip()!r}") from None
        if len(values) < 4:
            raise SourceError(path, None, f"line {line_no}: expected at least 4 numbers, got {len(values)}")
        rows.append(None if any(math.isnan(v) for v in values[:4]) else values)
    return rows


def box_from_one_based(x: float, y: float, w: float, h: float) -> Box | None:
    """A 1-based (MATLAB) x, y, w, h box as a 0-based ``Box``; None for empty/degenerate boxes."""
    if not (w > 0 and h > 0) or not all(math.isfinite(v) for v in (x, y, w, h)):
        return None
    return Box(x=x - 1.0, y=y - 1.0, w=w, h=h)
