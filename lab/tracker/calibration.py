"""Calibration of the PL constants by replaying recorded PSR series through the state machine.

    python -m lab.tracker.experiments stats --otb ../shared/data/otb --out DIR   # records
    python -m lab.tracker.calibration DIR --otb ../shared/data/otb

``stats`` records, per OTB sequence, the TargetTracks of a run with the default settings. Here
their PSR series are fed again through :class:`Credibility` for a grid of (w_min, k_low) and
(w_max, k_recover), without re-running the tracker. That is exact up to the first frame where
a variant's PL differs from the recorded run's (the model learns differently from there on), so
it ranks the settings, it does not replace the full runs of ``experiments jogging``.

Per variant it counts, over every sequence: false-alarm frames (PL != 0 while the box is on the
target, IoU >= 0.5, outside Jogging-1's occlusion), 0 -> 1 transitions, and on Jogging-1 the
first frame with PL != 0 (occlusion starts at 70) and the first frame back at PL = 0.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

from lab.tracker.experiments import OCCLUSION, overlaps_of
from lab.tracker.results_io import read_messages
from services.tracker.credibility import Credibility
from services.tracker.credibility_settings import CredibilitySettings
from shared.schemas import TargetTrack


def replay(tracks: list[TargetTrack], settings: CredibilitySettings) -> np.ndarray:
    """PL per frame (the init frame is 0) when the recorded PSRs drive ``settings``."""
    credibility = Credibility(settings)
    pls = [0]
    for track in tracks[1:]:
        pls.append(credibility.update(track.psr, None, track.stamp_ns / 1e9).pl)
    return np.array(pls)


def evaluate(runs: dict[str, tuple[list[TargetTrack], np.ndarray]],
             settings: CredibilitySettings) -> dict[str, float]:
    false_frames = transitions = 0
    first_lost = back = -1
    for name, (tracks, ious) in runs.items():
        pl = replay(tracks, settings)
        frame = np.array([t.frame_seq for t in tracks])
        real_absence = (frame >= OCCLUSION[0]) & (frame <= OCCLUSION[1]) if name == "Jogging-1" else False
        false_frames += int(((pl != 0) & (ious >= 0.5) & ~real_absence).sum())
        transitions += int(((pl[1:] != 0) & (pl[:-1] == 0)).sum())
        if name == "Jogging-1":
            lost = frame[(pl != 0) & (frame >= OCCLUSION[0] - 5)]
            first_lost = int(lost[0]) if lost.size else -1
            later = frame[(pl == 0) & (frame > max(first_lost, OCCLUSION[1]))] if first_lost > 0 else frame[:0]
            back = int(later[0]) if later.size else -1
    return {"false_frames": false_frames, "transitions": transitions, "jog_first_lost": first_lost,
            "jog_back": back}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.calibration", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recordings", type=Path, help="the --out folder of `experiments stats`")
    parser.add_argument("--otb", type=Path, required=True, help="OTB root (for the ground truth)")
    args = parser.parse_args(argv)
    runs: dict[str, tuple[list[TargetTrack], np.ndarray]] = {}
    for path in sorted(args.recordings.glob("*_default.jsonl")):
        name = path.name.removesuffix("_default.jsonl")
        folder, _, target = name.partition("-")
        truth = _truth(args.otb / folder, int(target) if target else None)
        tracks = read_messages(path, TargetTrack)
        runs[name] = (tracks, overlaps_of(tracks, truth))
    if not runs:
        sys.stderr.write(f"no *_default.jsonl in {args.recordings}: run `experiments stats` first\n")
        return 1
    base = CredibilitySettings()
    out = sys.stdout
    out.write(f"sequences: {', '.join(runs)}; {sum(len(t) for t, _ in runs.values())} frames\n")
    out.write("w_min k_low | false-alarm frames  0->1 transitions | Jogging-1 first PL!=0, back to 0\n")
    for w_min, k_low in itertools.product((0.4, 0.5, 0.55, 0.6, 0.65, 0.7), (1, 2, 3, 5)):
        s = base.model_copy(update={"w_min": w_min, "k_low": k_low, "w_max": max(base.w_max, w_min)})
        r = evaluate(runs, s)
        out.write(f"{w_min:5.2f} {k_low:5d} | {r['false_frames']:18d} {r['transitions']:17d} | "
                  f"{r['jog_first_lost']:4d} {r['jog_back']:4d}\n")
    out.write(f"\nw_max k_recover (w_min {base.w_min}, k_low {base.k_low}) | false-alarm frames | "
              f"Jogging-1 first PL!=0, back to 0\n")
    for w_max, k_recover in itertools.product((0.6, 0.7, 0.8, 0.9, 1.0), (1, 3, 5, 8)):
        s = base.model_copy(update={"w_max": w_max, "k_recover": k_recover})
        r = evaluate(runs, s)
        out.write(f"{w_max:5.2f} {k_recover:9d} | {r['false_frames']:18d} | {r['jog_first_lost']:4d} "
                  f"{r['jog_back']:4d}\n")
    return 0


def _truth(folder: Path, target: int | None) -> list:
    from lab.tracker.longterm import read_groundtruth

    name = f"groundtruth_rect_{target}.txt" if target else "groundtruth_rect.txt"
    return read_groundtruth(folder / name, "xywh", one_based=True)


if __name__ == "__main__":
    raise SystemExit(main())
