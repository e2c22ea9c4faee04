"""Cameras and videos through OpenCV (webcam index, video file, RTSP/HTTP URL) and RealSense.

OpenCV sources are RGB only with the nominal pinhole intrinsics. Video files are not live:
their frames are paced by the file's frame rate (``CAP_PROP_FPS``, else 30 Hz) and stamped by
position; a device or a stream is live (frames at the device's pace, stamped on arrival).

RealSense needs the optional ``pyrealsense2`` package (``pip install humanfollow[realsense]``):
colour and depth are streamed at the same size and depth is aligned to colour with
``rs.align``; intrinsics are the colour stream's. Depth units are converted to millimetres.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from services.camera.frames import SourceError, SourceFrame, nominal_intrinsics
from shared.schemas import CameraIntrinsics

DEFAULT_VIDEO_HZ = 30.0


class OpenCvSource:
    """Frames from ``cv2.VideoCapture``: an integer device index, a file path or a URL."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.name = f"opencv:{spec}"
        self.is_file = Path(spec).is_file()
        self.live = not self.is_file
        if not self.is_file and not spec.isdigit() and "://" not in spec:
            raise SourceError(spec, None, "no such video file (nor a device index or URL)")
        target: int | str = int(spec) if spec.isdigit() else spec
        self.capture = cv2.VideoCapture(target)
        if not self.capture.isOpened():
            raise SourceError(spec, None, "OpenCV cannot open this camera/video")
        fps = float(self.capture.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0.0 < fps < 1000.0 else DEFAULT_VIDEO_HZ
        self.frame_count = int(self.capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0) if self.is_file else 0

    def __iter__(self) -> Iterator[SourceFrame]:
        intrinsics: CameraIntrinsics | None = None
        index = 0
        while True:
            ok, bgr = self.capture.read()
            if not ok or bgr is None:
                if self.is_file and self.frame_count > 0 and index < self.frame_count - 1:
                    raise SourceError(self.spec, index,
                                      f"video ends early or frame is corrupt ({self.frame_count} frames declared)")
                if not self.is_file:
                    raise SourceError(self.spec, index, "camera/stream stopped delivering frames")
                return
            stamp = round(index * 1e9 / self.fps) if self.is_file else time.time_ns()
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            if intrinsics is None or (intrinsics.height, intrinsics.width) != rgb.shape[:2]:
                intrinsics = nominal_intrinsics(rgb.shape[1], rgb.shape[0])
            yield SourceFrame(index, stamp, rgb, None, intrinsics, None)
            index += 1

    def close(self) -> None:
        self.capture.release()


def _import_realsense():
    try:
        return importlib.import_module("pyrealsense2")
    except ImportError:
        raise SourceError(
            "realsense", None,
            "the optional package pyrealsense2 is not installed (pip install 'humanfollow[realsense]')",
        ) from None


class RealSenseSource:
    """Intel RealSense colour + depth aligned to colour."""

    live = True

    def __init__(self, width: int = 640, height: int = 480, fps: int = 30) -> None:
        self.name = "realsense"
        rs = _import_realsense()
        self.rs = rs
        if len(rs.context().query_devices()) == 0:
            raise SourceError("realsense", None, "no RealSense device connected")
        config = rs.config()
        config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        self.pipeline = rs.pipeline()
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as error:
            raise SourceError("realsense", None, f"cannot start streaming: {error}") from None
        self.depth_to_mm = profile.get_device().first_depth_sensor().get_depth_scale() * 1000.0
        colour = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = CameraIntrinsics(
            fx=colour.fx, fy=colour.fy, cx=colour.ppx, cy=colour.ppy, width=colour.width, height=colour.height,
        )
        self.align = rs.align(rs.stream.color)

    def __iter__(self) -> Iterator[SourceFrame]:
        index = 0
        while True:
            try:
                frames = self.align.process(self.pipeline.wait_for_frames(5000))
            except RuntimeError as error:
                raise SourceError("realsense", index, f"no frames from the device: {error}") from None
            colour, depth = frames.get_color_frame(), frames.get_depth_frame()
            if not colour or not depth:
                continue
            rgb = np.asanyarray(colour.get_data()).copy()
            raw = np.asanyarray(depth.get_data())
            if abs(self.depth_to_mm - 1.0) > 1e-6:
                raw = np.clip(np.rint(raw * self.depth_to_mm), 0, 65535)
            yield SourceFrame(index, time.time_ns(), rgb, raw.astype(np.uint16), self.intrinsics, None)
            index += 1

    def close(self) -> None:
        self.pipeline.stop()
