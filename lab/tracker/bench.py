"""Benchmark ECO-HC against OpenCV CSRT and KCF on OTB person sequences, side by side.

    python -m lab.tracker.bench --otb ../shared/data/otb [--sequences Jogging-1 Girl]
        [--out reports/tracker-bench] [--threads 1] [--no-opencv] [--profile]

All frames are decoded first; each tracker then runs on the same frames and initial boxes in
this one process, timed per frame (init + track, decoding excluded). Writes ``results.md``,
``results.json`` and ``success.png`` into ``--out``. ``--profile`` adds the per-stage ECO
profile and a cProfile listing of one more ECO pass.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import logging
import pstats
import sys
from pathlib import Path

from services.tracker.eco import EcoSettings
from services.tracker.eco.threads import pin_threads

from .benchmark.otb import DEFAULT_TARGETS, load_target
from .benchmark.report import (
    frame_time_table,
    markdown_table,
    stage_table,
    success_plot,
    summarise,
)
from .benchmark.runners import opencv_available, run_eco, run_opencv

logger = logging.getLogger("tracker.bench")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.bench", description=__doc__.split("\n")[0])
    parser.add_argument("--otb", type=Path, required=True, help="folder with the OTB sequences")
    parser.add_argument("--sequences", nargs="+", default=[t[0] for t in DEFAULT_TARGETS],
                        choices=[t[0] for t in DEFAULT_TARGETS], help="targets to run (default: all five)")
    parser.add_argument("--out", type=Path, default=Path("reports/tracker-bench"), help="output folder")
    parser.add_argument("--threads", type=int, default=1, help="BLAS/OpenCV threads for every tracker")
    parser.add_argument("--no-opencv", action="store_true", help="run only ECO-HC")
    parser.add_argument("--profile", action="store_true", help="print the ECO per-stage profile and a cProfile listing")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    pin_threads(args.threads)
    settings = EcoSettings(num_threads=args.threads)
    kinds = [] if args.no_opencv else ["CSRT", "KCF"]
    for kind in list(kinds):
        if not opencv_available(kind):
            logger.warning("cv2.Tracker%s is missing: install the benchmark extra "
                           "(pip install opencv-contrib-python-headless==5.0.0.93); skipping %s", kind, kind)
            kinds.remove(kind)
    runs, summaries = [], []
    for name in args.sequences:
        _, folder, truth_file = next(t for t in DEFAULT_TARGETS if t[0] == name)
        target = load_target(args.otb, name, folder, truth_file)
        logger.info("%s: %d frames %dx%d", name, len(target.frames_rgb), target.frames_rgb[0].shape[1],
                    target.frames_rgb[0].shape[0])
        target_runs = [run_eco(target, settings)] + [run_opencv(target, kind) for kind in kinds]
        for run in target_runs:
            summary = summarise(run, target)
            logger.info("  %-14s fps %6.1f (CPU %6.1f)  AUC %.3f  prec %.3f", run.tracker, summary.fps, summary.cpu_fps,
                        summary.auc, summary.precision)
            runs.append(run)
            summaries.append(summary)
    args.out.mkdir(parents=True, exist_ok=True)
    command = "python -m lab.tracker.bench " + " ".join(argv if argv is not None else sys.argv[1:])
    report = [f"Command: `{command}`", "", markdown_table(summaries), "",
              "Per-frame time of the tracked frames (ms):", "", frame_time_table(runs)]
    if args.profile:
        report += ["", "ECO-HC per-stage profile (all targets):", "", stage_table(runs)]
    text = "\n".join(report) + "\n"
    (args.out / "results.md").write_text(text)
    (args.out / "results.json").write_text(json.dumps([
        {"tracker": s.tracker, "target": s.target, "frames": s.frames, "fps": s.fps, "cpu_fps": s.cpu_fps, "auc": s.auc,
         "precision20": s.precision, "mean_iou": s.mean_iou, "cpu_frame_ms": s.track_ms,
         "cpu_training_frame_ms": s.train_ms}
        for s in summaries], indent=2))
    success_plot(summaries, args.out / "success.png")
    print(text)
    if args.profile:
        profile_once(args, settings)
    return 0


def profile_once(args: argparse.Namespace, settings: EcoSettings) -> None:
    """cProfile of one more ECO pass over the first selected target (top 25 by own time)."""
    name = args.sequences[0]
    _, folder, truth_file = next(t for t in DEFAULT_TARGETS if t[0] == name)
    target = load_target(args.otb, name, folder, truth_file)
    profiler = cProfile.Profile()
    profiler.enable()
    run_eco(target, settings)
    profiler.disable()
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(25)
    print(f"cProfile of ECO-HC on {name}:\n{stream.getvalue()}")


if __name__ == "__main__":
    raise SystemExit(main())
