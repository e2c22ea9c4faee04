"""Camera frames a consumer may use: a plausible size and camera model, the same all stream long.

A frame stream's geometry (image size and intrinsics) is fixed while the camera runs: the
tracker's model, a box in an init and a track's centre are all in that image's pixels. So
:class:`FrameGate` locks onto the geometry of the first frame it accepts and refuses frames with
another geometry -- a burst of 64x48 frames injected into the stream, or a frame whose intrinsics
claim another lens -- until the stream *restarts*.

A restart is the source numbering its frames from the start again: ``seq`` at most
``RESTART_SEQ`` (cameras and the simulator count from 0 or 1) and lower than the last accepted
frame's. That is what a restarted camera or simulator does; it is not what an interleaved
stream of a few bad frames looks like, whose numbers go on from wherever its sender started.
Frames below ``min_size_px`` are refused whatever their number: nothing can be tracked in them.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from shared.plausibility import Implausible
from shared.schemas import CameraIntrinsics, RGBDFrame

RESTART_SEQ = 1
"""A frame numbered at most this, after a higher number, starts a new stream."""


class FrameLimits(BaseModel):
    """What a frame must satisfy to be used."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_size_px: tuple[int, int] = Field(
        default=(80, 60), description="smallest usable (width, height); smaller frames are refused, px")
    max_size_px: tuple[int, int] = Field(
        default=(8192, 8192), description="largest plausible (width, height), px")
    focal_range_widths: tuple[float, float] = Field(
        default=(0.05, 50.0), description="plausible focal length, in image widths (fx / width)")
    fixed_geometry: bool = Field(
        default=True, description="refuse frames whose size or intrinsics change mid-stream (off: a test or "
        "a tool feeding unrelated images)")


class FrameGate:
    """Stateful check of one frame stream (see the module docstring)."""

    def __init__(self, limits: FrameLimits) -> None:
        self.limits = limits
        self.geometry: CameraIntrinsics | None = None
        self._last_seq: int | None = None
        self.restarts = 0

    def check(self, frame: RGBDFrame) -> Implausible | None:
        """None if ``frame`` may be used (and it becomes part of the stream), else why not."""
        problem = plausible_geometry(frame.intrinsics, self.limits)
        if problem is not None:
            return problem
        restart = self._last_seq is not None and frame.seq <= RESTART_SEQ and frame.seq < self._last_seq
        if self.limits.fixed_geometry and self.geometry is not None and frame.intrinsics != self.geometry \
                and not restart:
            old, new = self.geometry, frame.intrinsics
            return Implausible("frame-geometry-changed",
                               f"frame {frame.seq} is {new.width}x{new.height} (fx {new.fx:.4g}), the stream "
                               f"{old.width}x{old.height} (fx {old.fx:.4g}); not a restart (seq {frame.seq} "
                               f"after {self._last_seq})")
        if restart:
            self.restarts += 1
        self.geometry = frame.intrinsics
        self._last_seq = frame.seq
        return None


def plausible_geometry(intrinsics: CameraIntrinsics, limits: FrameLimits) -> Implausible | None:
    """The image size and pinhole model, on their own (no stream state)."""
    width, height = intrinsics.width, intrinsics.height
    (min_w, min_h), (max_w, max_h) = limits.min_size_px, limits.max_size_px
    if width < min_w or height < min_h:
        return Implausible("frame-too-small", f"{width}x{height} frame, below {min_w}x{min_h}")
    if width > max_w or height > max_h:
        return Implausible("frame-too-large", f"{width}x{height} frame, above {max_w}x{max_h}")
    low, high = limits.focal_range_widths
    values = (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy, intrinsics.depth_scale)
    if not all(v == v and abs(v) != float("inf") for v in values) \
            or not (low * width <= intrinsics.fx <= high * width and low * width <= intrinsics.fy <= high * width) \
            or not (0.0 <= intrinsics.cx <= width and 0.0 <= intrinsics.cy <= height):
        return Implausible("frame-intrinsics-implausible",
                           f"fx {intrinsics.fx:.4g}, fy {intrinsics.fy:.4g}, centre ({intrinsics.cx:.4g}, "
                           f"{intrinsics.cy:.4g}) for a {width}x{height} image")
    return None
