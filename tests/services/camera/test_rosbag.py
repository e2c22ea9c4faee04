"""ROS 1 and ROS 2 bags (sqlite3 and MCAP storage) as camera sources."""

from __future__ import annotations

import numpy as np
import pytest

from services.camera.frames import SourceError
from services.camera.rosbag import RosbagSource
from services.camera.sources import open_source
from tests.services.camera.fixtures import HEIGHT, WIDTH, depth_pattern, pattern
from tests.services.camera.rosbags_fixture import K, make_bag


@pytest.mark.parametrize("ros1, storage", [(False, "sqlite3"), (False, "mcap"), (True, "bag")])
def test_colour_depth_and_camera_info(tmp_path, ros1, storage) -> None:
    path = make_bag(tmp_path / ("cam.bag" if ros1 else "cam"), ros1=ros1, storage=storage, frames=4)
    source = open_source(f"rosbag:{path}")
    frames = list(source)
    source.close()
    assert len(frames) == 4
    for index, frame in enumerate(frames):
        assert np.array_equal(frame.rgb, pattern(index))
        assert np.array_equal(frame.depth, depth_pattern(index))
    k = frames[0].intrinsics
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (K[0], K[4], K[2], K[5], WIDTH, HEIGHT)
    assert frames[1].time_ns - frames[0].time_ns == 33_333_333  # header stamps, not bag times


def test_32fc1_metres_become_millimetres_nan_becomes_zero(tmp_path) -> None:
    path = make_bag(tmp_path / "bag", depth_encoding="32FC1", frames=2)
    frames = list(RosbagSource(path))
    assert np.array_equal(frames[1].depth, depth_pattern(1))
    assert frames[1].depth[0, 0] == 0


def test_bgr_with_row_padding(tmp_path) -> None:
    frames = list(RosbagSource(make_bag(tmp_path / "bag", colour_encoding="bgr8", pad=8, frames=2)))
    assert np.array_equal(frames[1].rgb, pattern(1))


def test_pairing_window_rejects_far_depth(tmp_path) -> None:
    path = make_bag(tmp_path / "bag", depth_offset_ns=25_000_000, frames=3)
    near = list(RosbagSource(path, pair_tolerance_ns=30_000_000))
    assert all(f.depth is not None for f in near)
    # depth 25 ms after colour k is 8.3 ms before colour k+1: with a 10 ms window it pairs with k+1
    mid = list(RosbagSource(path, pair_tolerance_ns=10_000_000))
    assert mid[0].depth is None and np.array_equal(mid[1].depth, depth_pattern(0))
    far = list(RosbagSource(path, pair_tolerance_ns=5_000_000))
    assert all(f.depth is None for f in far)


def test_colour_only_bag(tmp_path) -> None:
    frames = list(RosbagSource(make_bag(tmp_path / "bag", depth_encoding=None, frames=3)))
    assert len(frames) == 3 and all(f.depth is None for f in frames)


def test_unreadable_bag_and_missing_topic(tmp_path) -> None:
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 50)
    with pytest.raises(SourceError, match="bad.bag"):
        list(RosbagSource(bad))
    path = make_bag(tmp_path / "bag", frames=1)
    with pytest.raises(SourceError, match="no image topic '/nope'"):
        RosbagSource(path, colour_topic="/nope")
