"""The frame gate (shared.frame_gate): tiny frames, geometry changes mid-stream, restarts."""

from __future__ import annotations

import numpy as np

from shared.frame_gate import FrameGate, FrameLimits
from shared.schemas import CameraIntrinsics, RGBDFrame


def frame(seq: int, width: int = 160, height: int = 120, fx: float = 140.0) -> RGBDFrame:
    intrinsics = CameraIntrinsics(fx=fx, fy=fx, cx=width / 2, cy=height / 2, width=width, height=height)
    return RGBDFrame(stamp_ns=seq, seq=seq, intrinsics=intrinsics, rgb=np.zeros((height, width, 3), np.uint8))


def kinds(gate: FrameGate, frames: list[RGBDFrame]) -> list[str | None]:
    return [None if (p := gate.check(f)) is None else p.kind for f in frames]


def test_a_burst_of_tiny_frames_is_refused_and_the_stream_goes_on() -> None:
    gate = FrameGate(FrameLimits())
    stream = [frame(i) for i in range(5)] + [frame(5 + i, 64, 48) for i in range(60)] + [frame(65), frame(66)]
    verdicts = kinds(gate, stream)
    assert verdicts[:5] == [None] * 5 and verdicts[-2:] == [None, None]
    assert set(verdicts[5:65]) == {"frame-too-small"}


def test_a_size_or_intrinsics_change_mid_stream_is_refused_unless_the_stream_restarts() -> None:
    gate = FrameGate(FrameLimits())
    assert kinds(gate, [frame(0), frame(1), frame(2, 320, 240), frame(3, fx=300.0), frame(4)]) == [
        None, None, "frame-geometry-changed", "frame-geometry-changed", None]
    assert kinds(gate, [frame(1, 320, 240), frame(2, 320, 240), frame(3)]) == [None, None, "frame-geometry-changed"]
    assert gate.restarts == 1


def test_implausible_intrinsics_and_huge_frames() -> None:
    gate = FrameGate(FrameLimits())
    assert kinds(gate, [frame(0, fx=1e308), frame(1, fx=0.5)]) == ["frame-intrinsics-implausible"] * 2
    huge = RGBDFrame.model_construct(stamp_ns=0, seq=2, intrinsics=CameraIntrinsics(
        fx=1e4, fy=1e4, cx=5e3, cy=5e3, width=10_000, height=10_000))
    assert kinds(gate, [huge]) == ["frame-too-large"]
    assert gate.geometry is None
