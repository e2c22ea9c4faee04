"""Run the pure tracking pipeline over a recording with ground truth (simulator renders, PTB).

    python -m services.sim render short_disappearance --out /tmp/sim/short.mcap
    python -m lab.tracker.replay_eval /tmp/sim/short.mcap [--out DIR] [--min-visible 0.5]

Reads the ``RGBDFrame`` and ``GroundTruth`` messages of an MCAP recording (the recorder's layout),
starts on the first frame whose ground truth has a box, and runs ECO-HC + credibility with the
depth of the frames, high-confidence update on and off. Per run it prints the PL transitions, the
frames learned while PL >= 1, the mean IoU over visible frames, the VOT long-term F-score
(confidence 1 - PL/2 and PSR/PSR_Aver; the target counts as absent when it has no box or less
than ``--min-visible`` of it is visible) and, for the depth constants, how the measured target
depth compares with the truth (``target_distance_m``) and how much it moves from one credible
frame to the next. Writes ``<name>_hc_<on|off>.jsonl`` and the Fig. 7-style ``.png``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TypeVar

import numpy as np

from lab.tracker.experiments import _runs, make_following
from lab.tracker.indicators import describe, pl_changes, plot_indicators
from lab.tracker.longterm import (
    iou,
    longterm_scores,
    pl_confidence,
    psr_confidence,
)
from lab.tracker.results_io import write_jsonl
from services.tracker.following import FollowingSettings
from shared.codec import DecodeError, decode
from shared.recording.mcapfile import RecordingReader
from shared.schemas import Box, GroundTruth, Message, RGBDFrame, TargetTrack

log = logging.getLogger("humanfollow.tracker.replay_eval")
M = TypeVar("M", bound=Message)


def _decoded(path: Path, wanted: type[M]) -> Iterator[M]:
    kind = wanted.model_fields["type"].default
    for recorded in RecordingReader(path):
        if recorded.schema_name != kind:
            continue
        try:
            yield decode(recorded.payload, wanted)
        except DecodeError as error:
            log.error("skipping an undecodable %s: %s", kind, error)


def _xywh(box: Box) -> tuple[float, float, float, float]:
    return (box.x, box.y, box.w, box.h)


def run(path: Path, truth: dict[int, GroundTruth],
        settings: FollowingSettings) -> list[tuple[TargetTrack, GroundTruth]]:
    """Stream the frames through a fresh pipeline; (track, truth) per frame from the first box on."""
    following = make_following(settings)
    pairs: list[tuple[TargetTrack, GroundTruth]] = []
    for frame in _decoded(path, RGBDFrame):
        gt = truth.get(frame.seq)
        if gt is None:
            continue
        scale = frame.intrinsics.depth_scale
        t0 = time.perf_counter()
        if not following.active:
            if gt.target_box is None:
                continue
            verdict = following.start(frame.rgb, _xywh(gt.target_box), frame.depth, scale)
        else:
            verdict = following.step(frame.rgb, frame.stamp_ns / 1e9, frame.depth, scale)
        pairs.append((verdict.to_track(stamp_ns=frame.stamp_ns, seq=len(pairs), frame_seq=frame.seq,
                                       latency_ms=(time.perf_counter() - t0) * 1000.0), gt))
    return pairs


def report(name: str, pairs: list[tuple[TargetTrack, GroundTruth]], min_visible: float, out_dir: Path) -> None:
    tracks = [t for t, _ in pairs]
    visible = np.array([g.target_box is not None and g.visible_fraction >= min_visible for _, g in pairs])
    omega = np.array([iou(_xywh(t.box), _xywh(g.target_box)) if v and g.target_box is not None else 0.0
                      for (t, g), v in zip(pairs, visible)])
    lt_pl = longterm_scores(omega, pl_confidence([t.pl for t in tracks]), visible)
    lt_psr = longterm_scores(omega, psr_confidence([t.psr for t in tracks], [t.psr_aver for t in tracks]), visible)
    write_jsonl(out_dir / f"{name}.jsonl", tracks)
    plot_indicators(tracks, out_dir / f"{name}.png", name)
    out = sys.stdout
    out.write(f"=== {name}: {len(tracks)} frames, target absent (< {min_visible:.0%} visible) on frames "
              f"{_runs([t.frame_seq for t, v in zip(tracks, visible) if not v])}\n")
    out.write(f"  frames with PL != 0: {_runs([t.frame_seq for t in tracks if t.pl != 0])}\n  "
              + describe(pl_changes(tracks)).replace("\n", "\n  ") + "\n")
    out.write(f"  learning while PL >= 1: {_runs([t.frame_seq for t in tracks if t.learned and t.pl >= 1])}\n")
    out.write(f"  mean IoU over visible frames {omega[visible].mean():.3f}; VOT-LT F {lt_pl.f_score:.3f} "
              f"(Pr {lt_pl.precision:.3f}, Re {lt_pl.recall:.3f}) with 1 - PL/2, F {lt_psr.f_score:.3f} "
              f"with PSR/PSR_Aver\n")
    credible = [(t, g) for (t, g), v in zip(pairs, visible) if v and t.pl == 0 and t.depth_m > 0]
    errors = np.array([t.depth_m - g.target_distance_m for t, g in credible if g.target_distance_m is not None])
    steps = np.abs(np.diff([t.depth_m for t, _ in credible]))
    if errors.size:
        out.write(f"  depth - truth on credible visible frames: median {np.median(errors):+.3f} m, "
                  f"p95 |err| {np.percentile(np.abs(errors), 95):.3f} m; frame-to-frame |step| "
                  f"p99 {np.percentile(steps, 99):.3f} m, max {steps.max():.3f} m\n")
    invalid = sum(1 for t, v in zip(tracks, visible) if v and t.depth_m < 0)
    out.write(f"  depth invalid on {invalid} visible frames\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.replay_eval", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path, help="MCAP with RGBDFrame and GroundTruth messages")
    parser.add_argument("--out", type=Path, default=Path("/tmp/tracker_replay"), help="output folder")
    parser.add_argument("--min-visible", type=float, default=0.5,
                        help="share of the target that must be visible to count as present")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    truth = {g.frame_seq: g for g in _decoded(args.recording, GroundTruth)}
    if not truth:
        log.error("%s holds no GroundTruth messages", args.recording)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.recording.stem
    for on in (True, False):
        pairs = run(args.recording, truth, FollowingSettings(high_confidence_update=on))
        if not pairs:
            log.error("no frame of %s has a ground-truth box to start from", args.recording)
            return 1
        report(f"{stem}_hc_{'on' if on else 'off'}", pairs, args.min_visible, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
