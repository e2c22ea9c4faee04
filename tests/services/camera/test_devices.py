"""OpenCV video-file source and the RealSense missing-package error."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from services.camera.devices import OpenCvSource
from services.camera.frames import SourceError
from services.camera.sources import open_source
from tests.services.camera.fixtures import HEIGHT, WIDTH, make_video, pattern


def test_video_file_frames_rate_and_intrinsics(tmp_path) -> None:
    source = open_source(f"opencv:{make_video(tmp_path / 'clip.avi', frames=12, fps=15.0)}")
    assert not source.live
    frames = list(source)
    source.close()
    assert len(frames) == 12
    assert all(f.rgb.shape == (HEIGHT, WIDTH, 3) and f.depth is None for f in frames)
    assert np.abs(frames[7].rgb.astype(int) - pattern(7)).mean() < 8  # MJPG is lossy; RGB order kept
    assert frames[3].time_ns == round(3 * 1e9 / 15.0)
    assert frames[0].intrinsics.cx == WIDTH / 2


def test_missing_and_corrupt_video(tmp_path) -> None:
    with pytest.raises(SourceError, match="no such video file"):
        OpenCvSource(str(tmp_path / "none.avi"))
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"RIFF" + b"\x13" * 400)
    with pytest.raises(SourceError, match="junk.avi"):
        list(OpenCvSource(str(junk)))


def test_realsense_without_pyrealsense2_is_a_clear_error(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # makes the import fail as if not installed
    with pytest.raises(SourceError, match="pyrealsense2 is not installed"):
        open_source("realsense")


def test_truncated_video_names_file_and_frame(tmp_path) -> None:
    whole = make_video(tmp_path / "clip.avi", frames=12).read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(whole[: len(whole) // 2])
    got = []
    with pytest.raises(SourceError) as error:
        for frame in OpenCvSource(str(cut)):
            got.append(frame.index)
    assert error.value.frame == len(got) and "cut.avi" in str(error.value) and "12 frames declared" in str(error.value)


def test_realsense_without_a_device_is_a_clear_error(monkeypatch) -> None:
    import types

    fake = types.ModuleType("pyrealsense2")
    fake.context = lambda: types.SimpleNamespace(query_devices=lambda: [])
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake)
    with pytest.raises(SourceError, match="no RealSense device connected"):
        open_source("realsense")
