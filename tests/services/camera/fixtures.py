"""Small synthetic datasets, bags, videos and recordings written by the camera tests."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from services.camera.datasets import ptb_depth_from_mm
from shared.codec import encode
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.schemas import CameraIntrinsics, RGBDFrame

WIDTH, HEIGHT = 64, 48


def pattern(index: int, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """An RGB image that differs per frame: a bright square moving over a gradient."""
    y, x = np.mgrid[0:height, 0:width]
    image = np.stack([(x * 4) % 256, (y * 5) % 256, np.full_like(x, (index * 37) % 256)], axis=-1).astype(np.uint8)
    left = (index * 3) % (width - 12)
    image[10:22, left:left + 12] = (250, 250, 250)
    return image


def depth_pattern(index: int, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    """uint16 millimetres, incl. values using the top bits (> 8191 mm) and zeros (no reading)."""
    y, x = np.mgrid[0:height, 0:width]
    depth = (500 + 100 * x + 13 * y + index).astype(np.uint16)
    depth[0, :4] = 0
    depth[1, 0] = 65000
    return depth


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def make_otb(root: Path, frames: int = 5, separator: str = ",") -> Path:
    """OTB layout: img/0001.jpg..., groundtruth_rect.txt with 1-based boxes (last row empty box)."""
    for index in range(frames):
        write_rgb(root / "img" / f"{index + 1:04d}.jpg", pattern(index))
    rows = [separator.join(str(v) for v in (11 + i, 21, 8, 12)) for i in range(frames - 1)] + [separator.join("0000")]
    (root / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")
    return root


def make_ptb(root: Path, frames: int = 4, absent: tuple[int, ...] = (2,)) -> Path:
    """PTB layout with rotated-bit depth, frames.json K, and NaN truth rows for ``absent`` frames."""
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    for index in range(frames):
        n = index + 1
        stamp = 1000 + 33 * index
        assert cv2.imwrite(str(root / "rgb" / f"r-{stamp}-{n}.png"), cv2.cvtColor(pattern(index), cv2.COLOR_RGB2BGR))
        assert cv2.imwrite(str(root / "depth" / f"d-{stamp + 5}-{n}.png"), ptb_depth_from_mm(depth_pattern(index)))
    k = [[520.0, 0.0, 31.5], [0.0, 521.0, 23.5], [0.0, 0.0, 1.0]]
    (root / "frames.json").write_text(json.dumps({"K": k, "fov": [1.0, 0.8], "length": frames}))
    rows = ["NaN,NaN,NaN,NaN,1" if i in absent else f"{5 + i},6,10,20,0" for i in range(frames)]
    (root / f"{root.name}.txt").write_text("\n".join(rows) + "\n")
    return root


def make_video(path: Path, frames: int = 12, fps: float = 15.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (WIDTH, HEIGHT))
    assert writer.isOpened()
    for index in range(frames):
        writer.write(cv2.cvtColor(pattern(index), cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def frame_message(index: int, width: int = WIDTH, height: int = HEIGHT, with_depth: bool = True) -> RGBDFrame:
    intrinsics = CameraIntrinsics(fx=50.0, fy=50.0, cx=width / 2, cy=height / 2, width=width, height=height)
    return RGBDFrame(stamp_ns=1_000_000_000 + index * 33_000_000, seq=index, intrinsics=intrinsics,
                     rgb=pattern(index, width, height),
                     depth=depth_pattern(index, width, height) if with_depth else None)


def make_recording(path: Path, frames: int, key: str, gap_ns: int = 33_000_000, **writer_options) -> list[bytes]:
    """A recording of ``frames`` encoded frames on ``key``; returns the payloads in order."""
    writer = RecordingWriter(WriterSettings(codec="raw", path=path, **writer_options))
    payloads = []
    for index in range(frames):
        payload = encode(frame_message(index))
        writer.write(key, payload, "rgbd_frame", 5_000_000_000 + index * gap_ns, 1_000_000_000 + index)
        payloads.append(payload)
    writer.close()
    return payloads
