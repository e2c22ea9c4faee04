"""The scale-only diagnostic on a tiny synthetic OTB folder: a textured square that grows."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from lab.tracker import scale_oracle
from lab.tracker.benchmark.otb import discover, load_target
from services.tracker.eco import EcoSettings

FRAMES = 9
GROWTH = 1.03  # side ratio between consecutive frames


def _write_growing_square(folder: Path) -> None:
    rng = np.random.default_rng(3)
    background = cv2.GaussianBlur(rng.integers(0, 256, (160, 160, 3), dtype=np.uint8), (0, 0), 3)
    texture = rng.integers(0, 256, (6, 6, 3), dtype=np.uint8)
    (folder / "img").mkdir(parents=True)
    lines = []
    for i in range(FRAMES):
        side = round(40 * GROWTH**i)
        top = left = 80 - side // 2
        frame = background.copy()
        frame[top:top + side, left:left + side] = cv2.resize(texture, (side, side), interpolation=cv2.INTER_NEAREST)
        cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.png"), frame)
        lines.append(f"{left + 1},{top + 1},{side},{side}")
    (folder / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")


@pytest.fixture()
def otb(tmp_path: Path) -> Path:
    _write_growing_square(tmp_path / "otb" / "Grow")
    return tmp_path / "otb"


def test_scale_filter_follows_a_growing_square_at_the_true_centres(otb: Path) -> None:
    target = load_target(discover(otb)[0])
    boxes = scale_oracle.scale_only_boxes(target, EcoSettings())
    np.testing.assert_allclose(boxes[0], target.truth[0])
    centres = boxes[:, :2] + boxes[:, 2:] / 2
    np.testing.assert_allclose(centres, target.truth[:, :2] + target.truth[:, 2:] / 2)
    final = boxes[-1, 2] / boxes[0, 2]
    assert final == pytest.approx(GROWTH ** (FRAMES - 1), rel=0.06)  # it grew with the square (1.27x)
    result = scale_oracle.evaluate(target, EcoSettings())
    assert result.fixed_aspect_auc > 0.95  # a square keeps its aspect: the bound is the truth itself
    assert result.auc > 0.8 and abs(result.log_area_bias) < 0.1


def test_fixed_aspect_bound_keeps_the_area_and_the_first_aspect() -> None:
    truth = np.array([[0.0, 0.0, 10.0, 40.0], [5.0, 5.0, 20.0, 20.0]])
    heights = np.sqrt(truth[:, 2] * truth[:, 3] * 4.0)
    boxes = scale_oracle.centred_boxes(truth, heights, heights / 4.0)
    np.testing.assert_allclose(boxes[1], [10.0, -5.0, 10.0, 40.0])  # same centre and area, aspect 4


def test_cli_prints_the_table(otb: Path, capsys) -> None:
    assert scale_oracle.main(["--otb", str(otb), "--set", "scale_learning_rate=0.03"]) == 0
    out = capsys.readouterr().out
    assert "| Grow |" in out and "| mean of 1 |" in out
    with pytest.raises(SystemExit):
        scale_oracle.main(["--otb", str(otb), "--sequence", "Nope"])
