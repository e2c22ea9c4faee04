"""ECO-HC settings compared on every target, averaged over shifted first boxes.

    python -m lab.tracker.sweep --otb ../shared/data/otb [--offsets 3] [--sequence NAME ...]
        [--variant "NAME:FIELD=VALUE[,FIELD=VALUE...]" ...]

One run a target is a draw: on Girl, Soccer and Bolt a change at float-rounding level moves
the success AUC by up to 0.3, and the nine-target mean by about 0.02 (docs/tracker.md). So each
variant here (the defaults first, then every ``--variant``) runs every target ``--offsets``
times, the first box shifted by (0, 0), (+1, -1), (-1, +1), (+1, +1), (-1, -1) pixels (x, y) in
turn, as OTB's spatial robustness evaluation shifts it, and is scored against the unshifted
ground truth. Printed: a markdown table of the per-target AUC averaged over the offsets and
the mean, then each offset's nine-target mean (its spread is the noise a comparison must beat)
and the CPU seconds of all the variant's runs (init + track + learn; comparable only between
rows of one sweep, run at the same load). ECO-HC only, one thread, learning every frame (the
bench's ``run_eco``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from services.tracker.eco import EcoSettings
from services.tracker.eco.threads import pin_threads

from .bench import eco_settings
from .benchmark.otb import Target, iou, load_target, select_sequences, success_curve
from .benchmark.runners import run_eco

OFFSETS = ((0.0, 0.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (-1.0, -1.0))  # first-box shifts (x, y) in pixels


@dataclass(frozen=True)
class Variant:
    """A named settings variant."""

    name: str
    settings: EcoSettings


def parse_variant(spec: str) -> Variant:
    """``NAME:FIELD=VALUE[,FIELD=VALUE...]`` -> Variant (values read as JSON, as the bench's --set)."""
    name, sep, fields = spec.partition(":")
    if not name or not sep or not fields:
        raise ValueError(f"{spec!r}: expected NAME:FIELD=VALUE[,FIELD=VALUE...]")
    return Variant(name, eco_settings(fields.split(","), 1))


def shifted(target: Target, offset: tuple[float, float]) -> Target:
    """The target with its first box moved by ``offset`` (x, y); the other boxes unchanged."""
    truth = target.truth.copy()
    truth[0, :2] += offset
    return replace(target, truth=truth)


def auc_table(variant: Variant, targets: list[Target], offsets: int) -> tuple[np.ndarray, float]:
    """(offsets, targets) success AUC of ``variant`` against the unshifted ground truth, and its CPU seconds."""
    aucs = np.zeros((offsets, len(targets)))
    cpu = 0.0
    for i, offset in enumerate(OFFSETS[:offsets]):
        for j, target in enumerate(targets):
            result = run_eco(shifted(target, offset), variant.settings)
            aucs[i, j] = float(np.mean(success_curve(iou(result.boxes, target.truth))))
            cpu += result.init_cpu_seconds + float(result.frame_cpu_seconds.sum())
    return aucs, cpu


def row(name: str, aucs: np.ndarray, cpu_seconds: float) -> str:
    """One markdown row: the per-target means over the offsets, their mean, each offset's mean, CPU s."""
    per_target = aucs.mean(axis=0)
    spread = " / ".join(f"{m:.3f}" for m in aucs.mean(axis=1))
    return (f"| {name} | " + " | ".join(f"{a:.3f}" for a in per_target)
            + f" | {per_target.mean():.3f} | {spread} | {cpu_seconds:.1f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.sweep", description=__doc__.split("\n")[0])
    parser.add_argument("--otb", type=Path, required=True, help="an OTB-layout folder (one folder a sequence)")
    parser.add_argument("--sequence", dest="sequences", action="append", default=[],
                        metavar="NAME[=FOLDER:TRUTHFILE[:FIRST]]", help="targets to run (default: every one)")
    parser.add_argument("--offsets", type=int, default=3, choices=range(1, len(OFFSETS) + 1),
                        help="runs a target, each with the first box shifted differently (1-5)")
    parser.add_argument("--variant", dest="variants", action="append", default=[],
                        metavar="NAME:FIELD=VALUE[,...]", help="a settings variant besides the defaults, repeatable")
    args = parser.parse_args(argv)
    if not args.otb.is_dir():
        parser.error(f"--otb {args.otb}: not a folder")
    try:
        variants = [Variant("defaults", eco_settings([], 1))] + [parse_variant(v) for v in args.variants]
        sequences = select_sequences(args.otb, args.sequences)
    except ValueError as error:
        parser.error(str(error))
    if not sequences:
        parser.error(f"no OTB sequence in {args.otb}")
    pin_threads(1)
    targets = [load_target(s) for s in sequences]
    offsets = ", ".join(f"({x:+.0f}, {y:+.0f})" for x, y in OFFSETS[:args.offsets])
    print(f"Success AUC, mean over first-box offsets (x, y) {offsets}:\n")
    print("| variant | " + " | ".join(t.name for t in targets) + " | mean | mean per offset | CPU s |")
    print("|---|" + "---:|" * (len(targets) + 1) + "---|---:|", flush=True)
    for variant in variants:
        print(row(variant.name, *auc_table(variant, targets, args.offsets)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
