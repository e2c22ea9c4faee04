"""VOT long-term tracking measures: precision, recall and F-score over confidence thresholds.

Per frame t the tracker reports a box and a confidence c_t; Omega_t is the IoU of the box with the
ground truth, 0 when the target is absent (or the tracker reported nothing). For a threshold tau:

    Pr(tau) = mean of Omega_t over the frames with c_t >= tau      (what the tracker claims)
    Re(tau) = sum of Omega_t over the frames with c_t >= tau / N_visible
    F(tau)  = 2 Pr Re / (Pr + Re);  the reported F is max over tau (Pr, Re at that tau).

The confidence is 1 - PL/2 (0 credible -> 1, lost -> 0) or PSR / PSR_Aver. Ground truth with
absence comes from the PTB layout (one box a line, NaN or empty for an absent target) or from the
simulator's ``GroundTruth`` messages (``target_box`` None when absent).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from shared.boxes import iou_xywh as iou

BoxXYWH = tuple[float, float, float, float]


class LongTermScores(BaseModel):
    """F-score at its best threshold, with the precision and recall there."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    f_score: float
    precision: float
    recall: float
    threshold: float
    frames: int
    visible_frames: int


def overlaps(predicted: Sequence[BoxXYWH | None], truth: Sequence[BoxXYWH | None]) -> np.ndarray:
    """Omega_t: IoU per frame, 0 where either the target is absent or nothing was reported."""
    if len(predicted) != len(truth):
        raise ValueError(f"{len(predicted)} predictions for {len(truth)} ground-truth frames")
    return np.array([0.0 if p is None or g is None else iou(p, g) for p, g in zip(predicted, truth)])


def pl_confidence(pl: Sequence[int]) -> np.ndarray:
    """1 - PL/2: 1 while credible, 0.5 when not credible, 0 when lost."""
    return 1.0 - np.asarray(pl, dtype=np.float64) / 2.0


def psr_confidence(psr: Sequence[float], psr_aver: Sequence[float]) -> np.ndarray:
    """PSR / PSR_Aver (0 where the average is not positive yet)."""
    p, a = np.asarray(psr, np.float64), np.asarray(psr_aver, np.float64)
    return np.divide(p, a, out=np.zeros_like(p), where=a > 0)


def longterm_scores(overlap: np.ndarray, confidence: np.ndarray, visible: np.ndarray) -> LongTermScores:
    """Pr, Re and F maximised over every distinct confidence value as the threshold."""
    overlap, confidence = np.asarray(overlap, np.float64), np.asarray(confidence, np.float64)
    visible = np.asarray(visible, bool)
    if not overlap.shape == confidence.shape == visible.shape:
        raise ValueError("overlap, confidence and visible must have one value per frame")
    n_visible = int(visible.sum())
    best = LongTermScores(f_score=0.0, precision=0.0, recall=0.0, threshold=float("inf"),
                          frames=overlap.size, visible_frames=n_visible)
    if overlap.size == 0 or n_visible == 0:
        return best
    for tau in np.unique(confidence)[::-1]:
        claimed = confidence >= tau
        precision = float(overlap[claimed].mean())
        recall = float(overlap[claimed].sum()) / n_visible
        f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
        if f > best.f_score:
            best = best.model_copy(update={"f_score": f, "precision": precision, "recall": recall,
                                           "threshold": float(tau)})
    return best


def read_groundtruth(path: Path, layout: Literal["xywh", "xyxy"] = "xywh",
                     one_based: bool = True) -> list[BoxXYWH | None]:
    """One box a line (split on commas/whitespace); NaN, empty, or zero size = target absent.

    ``xyxy`` is the PTB layout (x1, y1, x2, y2[, occlusion flag]); ``xywh`` is OTB's. Extra
    columns after the four coordinates are ignored. Returned boxes are 0-based (x, y, w, h).
    """
    boxes: list[BoxXYWH | None] = []
    for line in path.read_text().splitlines():
        fields = [f for f in re.split(r"[,\s]+", line.strip()) if f]
        if len(fields) < 4:
            boxes.append(None)
            continue
        a, b, c, d = (float(f) for f in fields[:4])
        if layout == "xyxy":
            c, d = c - a, d - b
        if not all(np.isfinite([a, b, c, d])) or c <= 0 or d <= 0:
            boxes.append(None)
            continue
        offset = 1.0 if one_based else 0.0
        boxes.append((a - offset, b - offset, c, d))
    return boxes


def scores_from_recording(tracks_path: Path, truth_path: Path | None = None,
                          layout: Literal["xywh", "xyxy"] = "xyxy",
                          confidence: Literal["pl", "psr"] = "pl") -> LongTermScores:
    """Scores of the TargetTracks in a recording against GroundTruth messages of the same
    recording (simulator) or a ground-truth text file (``truth_path``, PTB/OTB layout, line i =
    frame_seq i). Frames with ground truth but no track count as reported-nothing (overlap 0,
    confidence 0)."""
    from lab.tracker.results_io import read_messages
    from shared.schemas import GroundTruth, TargetTrack

    tracks = {t.frame_seq: t for t in read_messages(tracks_path, TargetTrack)}
    if truth_path is None:
        truth_by_seq = {g.frame_seq: (None if g.target_box is None else
                                      (g.target_box.x, g.target_box.y, g.target_box.w, g.target_box.h))
                        for g in read_messages(tracks_path, GroundTruth)}
    else:
        truth_by_seq = dict(enumerate(read_groundtruth(truth_path, layout)))
    if not truth_by_seq:
        raise ValueError(f"no ground truth found for {tracks_path}")
    seqs = sorted(truth_by_seq)
    truth = [truth_by_seq[s] for s in seqs]
    found = [tracks.get(s) for s in seqs]
    predicted = [None if t is None else (t.box.x, t.box.y, t.box.w, t.box.h) for t in found]
    if confidence == "pl":
        conf = np.array([0.0 if t is None else 1.0 - t.pl / 2.0 for t in found])
    else:
        conf = np.array([0.0 if t is None or t.psr_aver <= 0 else t.psr / t.psr_aver for t in found])
    visible = np.array([g is not None for g in truth])
    return longterm_scores(overlaps(predicted, truth), conf, visible)


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m lab.tracker.longterm",
                                     description="VOT long-term precision / recall / F of a tracker recording")
    parser.add_argument("recording", type=Path, help=".mcap or .jsonl holding TargetTrack messages")
    parser.add_argument("--groundtruth", type=Path,
                        help="text ground truth (line i = frame_seq i); default: GroundTruth messages "
                             "in the recording")
    parser.add_argument("--layout", choices=("xywh", "xyxy"), default="xyxy",
                        help="text ground-truth columns (PTB: xyxy, OTB: xywh)")
    parser.add_argument("--confidence", choices=("pl", "psr"), default="pl",
                        help="pl: 1 - PL/2; psr: PSR / PSR_Aver")
    args = parser.parse_args(argv)
    try:
        scores = scores_from_recording(args.recording, args.groundtruth, args.layout, args.confidence)
    except (OSError, ValueError) as error:
        sys.stderr.write(f"error: {error}\n")
        return 1
    sys.stdout.write(f"{args.recording.name}: F {scores.f_score:.3f} (Pr {scores.precision:.3f}, "
                     f"Re {scores.recall:.3f} at tau {scores.threshold:.2f}); "
                     f"{scores.frames} frames, {scores.visible_frames} visible\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
