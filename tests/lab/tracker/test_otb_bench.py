"""Benchmark helpers: OTB parsing, measures, and the CLI on a tiny synthetic sequence."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from lab.tracker import bench
from lab.tracker.benchmark.otb import centre_error, iou, read_truth, success_curve


def test_read_truth_and_measures(tmp_path: Path) -> None:
    path = tmp_path / "gt.txt"
    path.write_text("11,21,10,20\n12\t22\t10\t20\n")
    truth = read_truth(path)
    np.testing.assert_array_equal(truth, [[10, 20, 10, 20], [11, 21, 10, 20]])
    boxes = np.array([[10, 20, 10, 20], [16, 21, 10, 20]], dtype=float)
    overlaps = iou(boxes, truth)
    np.testing.assert_allclose(overlaps, [1.0, 100 / 300])
    np.testing.assert_allclose(centre_error(boxes, truth), [0.0, 5.0])
    curve = success_curve(overlaps)
    assert curve[0] == 1.0 and curve[-1] == 0.0 and len(curve) == 21


def test_bench_cli_on_synthetic_sequence(tmp_path: Path, monkeypatch) -> None:
    rng = np.random.default_rng(0)
    background = cv2.GaussianBlur(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8), (0, 0), 2)
    target = cv2.resize(rng.integers(0, 256, (6, 6, 3), dtype=np.uint8), (24, 24), interpolation=cv2.INTER_NEAREST)
    seq = tmp_path / "otb" / "Girl"
    (seq / "img").mkdir(parents=True)
    lines = []
    for i in range(8):
        frame = background.copy()
        x, y = 60 + 2 * i, 40 + i
        frame[y:y + 24, x:x + 24] = target
        cv2.imwrite(str(seq / "img" / f"{i + 1:04d}.jpg"), frame)
        lines.append(f"{x + 1},{y + 1},24,24")
    (seq / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert bench.main(["--otb", str(tmp_path / "otb"), "--sequences", "Girl", "--out", str(out), "--no-opencv",
                       "--profile"]) == 0
    report = (out / "results.md").read_text()
    assert "ECO-HC (ours) | Girl | 8 |" in report and "features" in report
    assert (out / "success.png").stat().st_size > 1000
