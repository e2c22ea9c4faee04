"""The settings sweep over shifted first boxes, on a tiny synthetic OTB folder."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from lab.tracker import sweep
from lab.tracker.benchmark.otb import Target


def _write_walk(folder: Path, frames: int = 5) -> None:
    rng = np.random.default_rng(5)
    background = cv2.GaussianBlur(rng.integers(0, 256, (96, 128, 3), dtype=np.uint8), (0, 0), 2)
    square = cv2.resize(rng.integers(0, 256, (5, 5, 3), dtype=np.uint8), (20, 20), interpolation=cv2.INTER_NEAREST)
    (folder / "img").mkdir(parents=True)
    lines = []
    for i in range(frames):
        x, y = 40 + 2 * i, 30 + i
        frame = background.copy()
        frame[y:y + 20, x:x + 20] = square
        cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.png"), frame)
        lines.append(f"{x + 1},{y + 1},20,20")
    (folder / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")


def test_shifted_moves_only_the_first_box() -> None:
    truth = np.array([[10.0, 20.0, 5.0, 6.0], [11.0, 21.0, 5.0, 6.0]])
    target = Target("T", [], truth)
    moved = sweep.shifted(target, (1.0, -1.0))
    np.testing.assert_allclose(moved.truth, [[11.0, 19.0, 5.0, 6.0], [11.0, 21.0, 5.0, 6.0]])
    np.testing.assert_allclose(target.truth[0], [10.0, 20.0, 5.0, 6.0])  # the original is untouched


def test_parse_variant() -> None:
    variant = sweep.parse_variant("poly:scale_parabolic_refinement=true,scale_learning_rate=0.02")
    assert variant.name == "poly" and variant.settings.scale_parabolic_refinement is True
    assert variant.settings.scale_learning_rate == 0.02 and variant.settings.num_threads == 1
    for bad in ("poly", "poly:", ":scale_lambda=0.1", "x:no_such_field=1", "x:scale_lambda=-1"):
        with pytest.raises(ValueError):
            sweep.parse_variant(bad)


def test_cli_prints_one_row_per_variant(tmp_path: Path, capsys) -> None:
    _write_walk(tmp_path / "otb" / "Walk")
    assert sweep.main(["--otb", str(tmp_path / "otb"), "--offsets", "2",
                       "--variant", "slow:scale_learning_rate=0.01"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")]
    assert lines[0].startswith("| variant | Walk | mean |")
    rows = {line.split(" | ")[0][2:]: line.split(" | ") for line in lines[1:]}
    assert set(rows) == {"defaults", "slow"}
    for cells in rows.values():
        assert 0.5 < float(cells[1]) <= 1.0  # the square is followed from both first boxes
        assert len(cells[3].split(" / ")) == 2  # one mean per offset
        assert float(cells[4].rstrip(" |")) > 0.0  # the CPU seconds of the variant's runs
    with pytest.raises(SystemExit):
        sweep.main(["--otb", str(tmp_path / "otb"), "--offsets", "9"])
