"""The benchmark's sequence arguments and OTB result files, on a tiny synthetic OTB folder."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from lab.tracker import bench
from lab.tracker.benchmark.otb import OTB100, discover, load_target, parse_sequence, read_truth


def _write_sequence(folder: Path, frames: int, truth_files: dict[str, int], first: int = 1) -> None:
    """A moving textured square; each truth file follows it from image ``first`` (1-based lines)."""
    rng = np.random.default_rng(len(folder.name))
    background = cv2.GaussianBlur(rng.integers(0, 256, (96, 128, 3), dtype=np.uint8), (0, 0), 2)
    square = cv2.resize(rng.integers(0, 256, (5, 5, 3), dtype=np.uint8), (20, 20), interpolation=cv2.INTER_NEAREST)
    (folder / "img").mkdir(parents=True)
    positions = [(40 + 2 * i, 30 + i) for i in range(frames)]
    for i, (x, y) in enumerate(positions):
        frame = background.copy()
        frame[y:y + 20, x:x + 20] = square
        cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.jpg"), frame)
    for name, offset in truth_files.items():
        lines = [f"{x + 1 + offset},{y + 1}\t20 20" for x, y in positions[first - 1:]]
        (folder / name).write_text("\n".join(lines) + "\n")


@pytest.fixture()
def otb(tmp_path: Path) -> Path:
    root = tmp_path / "otb"
    _write_sequence(root / "Walk", 6, {"groundtruth_rect.txt": 0})
    _write_sequence(root / "Pair", 5, {"groundtruth_rect_1.txt": 0, "groundtruth_rect.2.txt": 3})
    _write_sequence(root / "Late", 7, {"gt.txt": 0}, first=4)
    (root / "notes").mkdir()  # not a sequence: no img/
    return root


def test_discover_gives_one_target_per_truth_file(otb: Path) -> None:
    found = discover(otb)
    assert [s.name for s in found] == ["Pair-1", "Pair-2", "Walk"]  # Late has no groundtruth_rect*.txt
    assert [s.truth_file for s in found] == ["groundtruth_rect_1.txt", "groundtruth_rect.2.txt", "groundtruth_rect.txt"]


def test_parse_sequence_by_name_and_by_location(otb: Path) -> None:
    found = discover(otb)
    assert parse_sequence("pair-2", otb, found)[0].truth_file == "groundtruth_rect.2.txt"
    late = parse_sequence("Late=Late:gt.txt:4", otb, found)[0]
    assert (late.name, late.folder, late.first_frame) == ("Late", otb / "Late", 4)
    absolute = parse_sequence(f"W={otb / 'Walk'}:groundtruth_rect.txt", otb, found)[0]
    assert absolute.folder == otb / "Walk" and absolute.first_frame == 1
    for bad in ("Nope", "X=Walk", "X=Walk:missing.txt", "X=Late:gt.txt:0", "=Walk:groundtruth_rect.txt"):
        with pytest.raises(ValueError):
            parse_sequence(bad, otb, found)
    with pytest.raises(ValueError, match="100 sequences missing"):
        parse_sequence("OTB100", otb, found)
    assert len(OTB100) == len(set(OTB100)) == 100


def test_load_target_starts_at_the_first_frame(otb: Path) -> None:
    late = load_target(parse_sequence("Late=Late:gt.txt:4", otb, discover(otb))[0])
    assert len(late.frames_rgb) == 4 and late.truth.shape == (4, 4)
    x, y = int(late.truth[0, 0]), int(late.truth[0, 1])
    assert x == 40 + 2 * 3 and y == 30 + 3  # image 0004 holds the square where line 1 puts it
    with pytest.raises(FileNotFoundError):
        load_target(parse_sequence("Late=Late:gt.txt:5", otb, discover(otb))[0])


def test_cli_runs_every_target_and_writes_otb_result_files(otb: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert bench.main(["--otb", str(otb), "--sequence", "Walk", "--sequence", "Pair-2", "Late=Late:gt.txt:4",
                       "--out", str(out), "--no-opencv"]) == 0
    rows = json.loads((out / "results.json").read_text())
    assert [r["target"] for r in rows] == ["Walk", "Pair-2", "Late"]
    for row in rows:
        result = out / row["result_file"]
        assert result.parent.name == "ECO-HC"
        boxes = read_truth(result)  # same format and 1-based convention as the ground truth
        assert len(boxes) == row["frames"]
        assert all(len(line.split(",")) == 4 for line in result.read_text().splitlines())
    walk_truth = read_truth(otb / "Walk" / "groundtruth_rect.txt")
    walk = read_truth(out / "results" / "ECO-HC" / "Walk.txt")
    np.testing.assert_allclose(walk[0], walk_truth[0], atol=0.01)  # frame 1 is the given box
    assert np.all(np.abs(walk - walk_truth)[:, :2] < 3.0)
    assert (out / "success.png").stat().st_size > 1000 and (out / "precision.png").stat().st_size > 1000
    report = (out / "results.md").read_text()
    assert "| ECO-HC (ours) | Walk | 6 |" in report and "mean of 3" in report


def test_cli_default_is_every_discovered_target(otb: Path, tmp_path: Path) -> None:
    args = bench.parse_args(["--otb", str(otb)])
    assert [t.name for t in args.targets] == ["Pair-1", "Pair-2", "Walk"]
    with pytest.raises(SystemExit):
        bench.parse_args(["--otb", str(otb), "--sequence", "Nope"])
    with pytest.raises(SystemExit):
        bench.parse_args(["--otb", str(tmp_path / "absent")])
    with pytest.raises(SystemExit):
        bench.parse_args(["--otb", str(otb), "--sequence", "Walk", "walk"])


def test_cli_settings_overrides(otb: Path) -> None:
    args = bench.parse_args(["--otb", str(otb), "--set", "scale_parabolic_refinement=true",
                             "--set", "output_sigma_factor=0.0714", "--threads", "1"])
    settings = args.settings
    assert settings.scale_parabolic_refinement is True and settings.output_sigma_factor == 0.0714
    assert settings.num_threads == 1 and settings.learning_rate == bench.EcoSettings().learning_rate
    for bad in ("no_such_field=1", "learning_rate", "learning_rate=2", "num_samples=many", "num_threads=2"):
        with pytest.raises(SystemExit):
            bench.parse_args(["--otb", str(otb), "--set", bad])
