"""OTB and PTB folder sources on fixtures written in the datasets' layouts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.camera.datasets import OtbSource, PtbSource, ptb_depth_from_mm, ptb_depth_to_mm
from services.camera.frames import SourceError, nominal_intrinsics
from services.camera.sources import open_source
from tests.services.camera.fixtures import HEIGHT, WIDTH, depth_pattern, make_otb, make_ptb, pattern


@pytest.mark.parametrize("separator", [",", "\t", " "])
def test_otb_frames_truth_and_nominal_intrinsics(tmp_path, separator) -> None:
    source = open_source(f"otb:{make_otb(tmp_path / 'Seq', frames=5, separator=separator)}")
    frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert all(f.depth is None and f.rgb.shape == (HEIGHT, WIDTH, 3) and f.rgb.dtype == np.uint8 for f in frames)
    # JPEG is lossy: compare loosely, but in RGB order (the blue channel carries the frame index)
    assert np.abs(frames[3].rgb.astype(int) - pattern(3)).mean() < 6
    assert frames[1].truth.target_box.x == 11.0 and frames[1].truth.target_box.y == 20.0  # 1-based -> 0-based
    assert frames[0].truth.target_box.w == 8 and frames[0].truth.target_box.h == 12
    assert frames[4].truth.target_box is None  # an empty 0,0,0,0 row means the target is absent
    assert abs(frames[2].time_ns - frames[1].time_ns - 1e9 / 30) <= 1
    k = frames[0].intrinsics
    assert (k.cx, k.cy) == (WIDTH / 2, HEIGHT / 2) and k.fx == k.fy
    assert math.isclose(math.degrees(2 * math.atan(WIDTH / 2 / k.fx)), 60.0)


def test_nominal_intrinsics_formula() -> None:
    k = nominal_intrinsics(640, 480)
    assert math.isclose(k.fx, 320 / math.tan(math.radians(30))) and k.fy == k.fx and (k.cx, k.cy) == (320, 240)


def test_otb_without_truth_file_and_more_images_than_rows(tmp_path) -> None:
    root = make_otb(tmp_path / "Seq", frames=3)
    (root / "groundtruth_rect.txt").write_text("1,1,5,5\n")
    frames = list(OtbSource(root))
    assert frames[0].truth.target_box.x == 0.0 and frames[1].truth is None and frames[2].truth is None


def test_otb_truncated_jpeg_names_file_and_frame_after_good_frames(tmp_path) -> None:
    root = make_otb(tmp_path / "Seq", frames=4)
    broken = root / "img" / "0003.jpg"
    broken.write_bytes(broken.read_bytes()[:200])
    got = []
    with pytest.raises(SourceError) as error:
        for frame in OtbSource(root):
            got.append(frame.index)
    assert got == [0, 1]
    assert error.value.frame == 2 and "0003.jpg" in str(error.value) and "truncated" in str(error.value)


def test_otb_garbage_image_and_missing_folder(tmp_path) -> None:
    root = make_otb(tmp_path / "Seq", frames=2)
    (root / "img" / "0002.jpg").write_bytes(b"this is not an image at all")
    with pytest.raises(SourceError, match=r"0002\.jpg: frame 1: not a decodable"):
        list(OtbSource(root))
    with pytest.raises(SourceError, match="img folder not found"):
        OtbSource(tmp_path / "nothing")


def test_ptb_depth_bit_rotation_round_trips_every_value() -> None:
    every = np.arange(65536, dtype=np.uint16)
    assert np.array_equal(ptb_depth_to_mm(ptb_depth_from_mm(every)), every)
    assert ptb_depth_to_mm(np.array([1000 << 3], np.uint16))[0] == 1000


def test_ptb_frames_depth_intrinsics_and_nan_truth(tmp_path) -> None:
    root = make_ptb(tmp_path / "bear_front", frames=4, absent=(2,))
    frames = list(open_source(f"ptb:{root}"))
    assert len(frames) == 4
    for frame in frames:
        assert np.array_equal(frame.depth, depth_pattern(frame.index))  # lossless PNG, rotation undone
        assert np.array_equal(frame.rgb, pattern(frame.index))
    k = frames[0].intrinsics
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (520.0, 521.0, 31.5, 23.5, WIDTH, HEIGHT)
    assert frames[2].truth is not None and frames[2].truth.target_box is None
    assert frames[3].truth.target_box.x == 8 and frames[3].truth.target_box.h == 20


def test_ptb_pairs_colour_and_depth_by_index(tmp_path) -> None:
    root = make_ptb(tmp_path / "seq", frames=4)
    next((root / "depth").glob("d-*-2.png")).unlink()  # frame 2 has colour only: skipped
    frames = list(PtbSource(root))
    assert len(frames) == 3
    assert np.array_equal(frames[1].rgb, pattern(2)) and np.array_equal(frames[1].depth, depth_pattern(2))


def test_ptb_bad_metadata_and_bad_depth(tmp_path) -> None:
    root = make_ptb(tmp_path / "seq", frames=2)
    (root / "frames.json").write_text('{"fov": [1, 1]}')
    with pytest.raises(SourceError, match="frames.json.*'K'"):
        PtbSource(root)
    root = make_ptb(tmp_path / "seq2", frames=2)
    depth = next((root / "depth").glob("d-*-2.png"))
    depth.write_bytes(depth.read_bytes()[:-30])
    with pytest.raises(SourceError) as error:
        list(PtbSource(root))
    assert error.value.frame == 1 and depth.name in str(error.value)


def test_unknown_source_scheme() -> None:
    with pytest.raises(SourceError, match="unknown source type 'webcam'"):
        open_source("webcam:0")
