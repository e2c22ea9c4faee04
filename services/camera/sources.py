"""``--source`` specifications -> source objects.

    replay:<recording.mcap>   otb:<dir>   ptb:<dir>   rosbag:<path>
    opencv:<index|url|file>   realsense
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from services.camera.frames import FrameSource, SourceError

SCHEMES = ("replay", "otb", "ptb", "rosbag", "opencv", "realsense")


class SourceOptions(BaseModel):
    """Options that only some sources use."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    colour_topic: str | None = Field(default=None, description="rosbag: colour image topic (default: auto)")
    depth_topic: str | None = Field(default=None, description="rosbag: depth image topic (default: auto)")
    pair_tolerance_ms: float = Field(default=20.0, gt=0, description="rosbag: max colour/depth stamp gap")
    width: int = Field(default=640, gt=0, description="realsense: stream width")
    height: int = Field(default=480, gt=0, description="realsense: stream height")
    fps: int = Field(default=30, gt=0, description="realsense: stream rate")


def open_source(spec: str, options: SourceOptions | None = None) -> FrameSource:
    """Open the source named by ``spec``; ``SourceError`` if it cannot be opened."""
    options = options or SourceOptions()
    scheme, _, target = spec.partition(":")
    if scheme not in SCHEMES:
        raise SourceError(spec, None, f"unknown source type {scheme!r}; use one of {', '.join(SCHEMES)}")
    if scheme != "realsense" and not target:
        raise SourceError(spec, None, f"{scheme}: needs a path or device after the colon")
    if scheme == "replay":
        from services.camera.mcap_source import RecordingSource
        return RecordingSource(target)
    if scheme == "otb":
        from services.camera.datasets import OtbSource
        return OtbSource(target)
    if scheme == "ptb":
        from services.camera.datasets import PtbSource
        return PtbSource(target)
    if scheme == "rosbag":
        from services.camera.rosbag import RosbagSource
        return RosbagSource(target, options.colour_topic, options.depth_topic,
                            round(options.pair_tolerance_ms * 1e6))
    if scheme == "opencv":
        from services.camera.devices import OpenCvSource
        return OpenCvSource(target)
    from services.camera.devices import RealSenseSource
    return RealSenseSource(options.width, options.height, options.fps)
