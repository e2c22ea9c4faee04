"""The paper's Fig. 11 against Fig. 12 on a synthetic RGB-D scene: does the model drift?

    python -m lab.tracker.drift [--cover-s 1 2 4] [--out DIR]

``scenes.DistractorScene``: the target (2 m) sways in place; a differently textured person
(1.2 m) walks in, stands in front of it for ``--cover-s`` seconds and walks out of the image.
For each cover duration the full pipeline (ECO-HC + credibility) runs with the high-confidence
update on and off, with depth; for the longest one also RGB only. Printed per run: frames with
PL != 0 and the transitions, frames learned while PL >= 1, the IoU with the target once the
distractor has gone, and the VOT long-term F-score (confidence 1 - PL/2; the target counts as
absent while less than half of it is visible). Writes ``<run>.jsonl`` and the Fig. 7-style
``<run>.png`` per run.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from lab.tracker.experiments import _runs, overlaps_of, run_sequence
from lab.tracker.indicators import describe, pl_changes, plot_indicators
from lab.tracker.longterm import iou, longterm_scores, pl_confidence
from lab.tracker.results_io import write_jsonl
from lab.tracker.scenes import DistractorScene, SceneSettings
from services.tracker.following import FollowingSettings

AFTER_LEAVE = 30
"""Frames after the distractor starts leaving before the IoU is scored (it has moved 120 px)."""


def run_cover(cover_s: float, fps: float, out_dir: Path, with_rgb: bool) -> bool:
    """All runs of one cover duration; True if every update-on run ends on the target."""
    scene = DistractorScene(SceneSettings(distractor_stop=round(cover_s * fps)))
    count = scene.leave + AFTER_LEAVE + 60
    rendered = [scene.frame(i) for i in range(count)]
    frames, depths = [f for f, _ in rendered], [d for _, d in rendered]
    truth = [scene.target_box(i) if scene.visible_fraction(i) >= 0.5 else None for i in range(count)]
    visible = np.array([g is not None for g in truth])
    out = sys.stdout
    out.write(f"\n##### cover {cover_s:g} s: target < 50% visible on frames "
              f"{_runs([i + 1 for i in range(count) if truth[i] is None])}; the distractor leaves "
              f"from frame {scene.leave + 1}\n")
    variants = [(True, True), (False, True)] + ([(True, False), (False, False)] if with_rgb else [])
    ok = True
    for on, use_depth in variants:
        name = f"drift_{cover_s:g}s_hc_{'on' if on else 'off'}_{'rgbd' if use_depth else 'rgb'}"
        tracks, _ = run_sequence(frames, scene.target_box(0), FollowingSettings(high_confidence_update=on),
                                 fps, depths if use_depth else None)
        ious = np.array([iou((t.box.x, t.box.y, t.box.w, t.box.h), scene.target_box(i))
                         for i, t in enumerate(tracks)])
        lt = longterm_scores(overlaps_of(tracks, truth), pl_confidence([t.pl for t in tracks]), visible)
        write_jsonl(out_dir / f"{name}.jsonl", tracks)
        plot_indicators(tracks, out_dir / f"{name}.png",
                        f"distractor in front for {cover_s:g} s, {'RGB-D' if use_depth else 'RGB'}, "
                        f"high-confidence update {'on' if on else 'off'}", x_axis="frame")
        final = ious[scene.leave + AFTER_LEAVE:]
        learned_lost = [t.frame_seq for t in tracks if t.learned and t.pl >= 1]
        out.write(f"=== {name}\n  frames with PL != 0: {_runs([t.frame_seq for t in tracks if t.pl != 0])}\n"
                  f"  {describe(pl_changes(tracks)).replace(chr(10), chr(10) + '  ')}\n"
                  f"  learning while PL >= 1: {_runs(learned_lost)}\n"
                  f"  IoU with the target after the distractor left (frames "
                  f"{scene.leave + AFTER_LEAVE + 1}-{count}): mean {final.mean():.2f}, min {final.min():.2f}\n"
                  f"  VOT-LT: F {lt.f_score:.3f} (Pr {lt.precision:.3f}, Re {lt.recall:.3f})\n")
        if on:
            ok &= bool(final.min() >= 0.5) and not learned_lost
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.drift", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cover-s", type=float, nargs="+", default=[1.0, 2.0, 4.0],
                        help="seconds the distractor stands in front of the target")
    parser.add_argument("--out", type=Path, default=Path("/tmp/tracker_drift"), help="output folder")
    parser.add_argument("--fps", type=float, default=30.0, help="frame rate of the stamps")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    longest = max(args.cover_s)
    results = [run_cover(c, args.fps, args.out, with_rgb=c == longest) for c in args.cover_s]
    return 0 if all(results) else 2


if __name__ == "__main__":
    raise SystemExit(main())
