"""Offline experiments of the credibility evaluation on OTB sequences (RGB only, no bus).

    python -m lab.tracker.experiments jogging --otb ../shared/data/otb/Jogging [--out DIR]
    python -m lab.tracker.experiments stats --otb ../shared/data/otb [--out DIR]

``jogging``: target 1 of Jogging hides behind a pole around frames 70-78. The full pipeline
(ECO-HC + credibility) runs twice, with the high-confidence update on and off; for each run it
writes ``<name>.jsonl`` (the TargetTracks), ``<name>.csv`` (per frame: IoU, PSR, PSR_Aver, PL,
learned) and ``<name>.png`` (the Fig. 7 indicators), and prints the frames where PL != 0, whether
any learning happened while PL >= 1, the IoU per frame and the issue's checks.

``stats``: the ratio PSR / PSR_Aver (average before the frame) on every sequence, split into
frames where the box is on the target (IoU >= 0.5) and frames where it is not, plus the
Jogging occlusion frames: the measurements behind the defaults of ``CredibilitySettings``.
OTB frames carry no time: stamps are frame / ``--fps``.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from lab.tracker.indicators import describe, pl_changes, plot_indicators
from lab.tracker.longterm import iou, read_groundtruth
from lab.tracker.results_io import write_jsonl
from services.tracker.following import BoxXYWH, Following, FollowingSettings
from shared.schemas import TargetTrack

log = logging.getLogger("humanfollow.tracker.experiments")

OCCLUSION = (70, 78)
"""1-based OTB frames of Jogging where target 1 is behind the pole."""
BACK_BY = 100
"""1-based frame from which the box must be on the runner (IoU >= 0.5) to the end."""


def load_otb(folder: Path, target: int | None = None) -> tuple[list[np.ndarray], list]:
    """RGB frames and 0-based ground-truth boxes of an OTB sequence."""
    names = sorted((folder / "img").glob("*.jpg"))
    if not names:
        raise FileNotFoundError(f"{folder}/img holds no .jpg frames")
    gt_name = f"groundtruth_rect_{target}.txt" if target else "groundtruth_rect.txt"
    truth = read_groundtruth(folder / gt_name, "xywh", one_based=True)
    frames = []
    for name in names[: len(truth)]:
        bgr = cv2.imread(str(name), cv2.IMREAD_COLOR)
        if bgr is None:
            raise OSError(f"cannot read {name}")
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return frames, truth[: len(frames)]


def make_following(settings: FollowingSettings) -> Following:
    return Following(settings)  # the tracker core named by settings.tracker


def run_sequence(frames: list[np.ndarray], init_box: BoxXYWH, settings: FollowingSettings, fps: float,
                 depths: list[np.ndarray] | None = None) -> tuple[list[TargetTrack], float]:
    """TargetTracks of every frame (the first is the init) and the mean ms per tracked frame.

    ``frame_seq`` is the 1-based OTB frame number (image ``0001.jpg`` is frame 1).
    """
    following = make_following(settings)
    depth_of = (lambda i: None) if depths is None else (lambda i: depths[i])
    tracks = [following.start(frames[0], init_box, depth_of(0)).to_track(
        stamp_ns=0, seq=1, frame_seq=1, latency_ms=0.0)]
    started = time.perf_counter()
    for index in range(1, len(frames)):
        t0 = time.perf_counter()
        verdict = following.step(frames[index], stamp_s=index / fps, depth=depth_of(index))
        tracks.append(verdict.to_track(stamp_ns=int(index / fps * 1e9), seq=index + 1, frame_seq=index + 1,
                                       latency_ms=(time.perf_counter() - t0) * 1000.0))
    per_frame_ms = (time.perf_counter() - started) * 1000.0 / max(1, len(frames) - 1)
    return tracks, per_frame_ms


def overlaps_of(tracks: list[TargetTrack], truth: list) -> np.ndarray:
    return np.array([0.0 if g is None else iou((t.box.x, t.box.y, t.box.w, t.box.h), g)
                     for t, g in zip(tracks, truth)])


def write_csv(path: Path, tracks: list[TargetTrack], ious: np.ndarray) -> None:
    lines = ["frame,iou,psr,psr_aver,pl,learned"]
    lines += [f"{t.frame_seq},{o:.3f},{t.psr:.3f},{t.psr_aver:.3f},{t.pl},{int(t.learned)}"
              for t, o in zip(tracks, ious)]
    path.write_text("\n".join(lines) + "\n")


def jogging_checks(tracks: list[TargetTrack], ious: np.ndarray) -> dict[str, bool]:
    """The issue's Done-when on Jogging target 1 (frames 1-based)."""
    pl = np.array([t.pl for t in tracks])
    frame = np.arange(1, len(tracks) + 1)
    during = (frame >= OCCLUSION[0]) & (frame <= OCCLUSION[1] + 5)
    after = frame > OCCLUSION[1]
    return {
        f"PL leaves 0 during the occlusion (frames {OCCLUSION[0]}-{OCCLUSION[1] + 5})": bool((pl[during] != 0).any()),
        "PL returns to 0 after it": bool((pl[after] == 0).any() and pl[frame == BACK_BY][0] == 0),
        "no learning while PL >= 1": not any(t.learned and t.pl >= 1 for t in tracks),
        f"IoU >= 0.5 from frame {BACK_BY} to the end": bool((ious[frame >= BACK_BY] >= 0.5).all()),
    }


def _runs(frames: Sequence[int]) -> str:
    """'70-79, 85' style list of 1-based frame numbers."""
    if not frames:
        return "none"
    spans, start, prev = [], frames[0], frames[0]
    for f in [*frames[1:], None]:
        if f is not None and f == prev + 1:
            prev = f
            continue
        spans.append(f"{start}-{prev}" if prev != start else f"{start}")
        if f is not None:
            start = prev = f
    return ", ".join(spans)


def jogging(args: argparse.Namespace) -> int:
    frames, truth = load_otb(args.otb, target=1)
    args.out.mkdir(parents=True, exist_ok=True)
    all_ok = True
    for name, on in (("jogging1_hc_on", True), ("jogging1_hc_off", False)):
        settings = FollowingSettings(high_confidence_update=on)
        tracks, ms = run_sequence(frames, truth[0], settings, args.fps)
        ious = overlaps_of(tracks, truth)
        write_jsonl(args.out / f"{name}.jsonl", tracks)
        write_csv(args.out / f"{name}.csv", tracks, ious)
        plot_indicators(tracks, args.out / f"{name}.png", f"Jogging target 1, high-confidence update "
                        f"{'on' if on else 'off'}", x_axis="frame")
        out = sys.stdout
        out.write(f"\n=== {name}: {len(tracks)} frames, {ms:.1f} ms/frame (track+credibility+learn) ===\n")
        out.write(f"frames with PL != 0: {_runs([t.frame_seq for t in tracks if t.pl != 0])}\n")
        out.write(describe(pl_changes(tracks)) + "\n")
        learned_lost = [t.frame_seq for t in tracks if t.learned and t.pl >= 1]
        out.write(f"learning while PL >= 1: {'never' if not learned_lost else _runs(learned_lost)}\n")
        out.write(f"mean IoU {ious.mean():.3f}; IoU >= 0.5 on {(ious >= 0.5).mean():.1%} of frames; "
                  f"frames with IoU < 0.5: {_runs([int(i) + 1 for i in np.flatnonzero(ious < 0.5)])}\n")
        out.write("IoU per frame (1-based, 10 a line):\n")
        for row in range(0, len(ious), 10):
            out.write(f"  {row + 1:4d}: " + " ".join(f"{v:.2f}" for v in ious[row:row + 10]) + "\n")
        out.write(f"min IoU from frame {BACK_BY}: {ious[BACK_BY - 1:].min():.2f}\n")
        for check, ok in jogging_checks(tracks, ious).items():
            verdict = ("PASS" if ok else "FAIL") if on else ("yes" if ok else "no")  # off: reported only
            out.write(f"[{verdict}] {check}\n")
            all_ok &= ok or not on
    return 0 if all_ok else 2


def stats(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    out = sys.stdout

    def q(a: np.ndarray, p: float) -> str:
        return f"{np.percentile(a, p):.2f}" if a.size else "-"

    out.write("sequence   frames  ratio=PSR/PSR_Aver(before) on target: p1 p5 p50 | off target (IoU<0.5): "
              "n p50 p95 | occlusion frames\n")
    for folder in sorted(p for p in args.otb.iterdir() if (p / "img").is_dir()):
        targets = sorted(int(m.group(1)) for f in folder.glob("groundtruth_rect_*.txt")
                         if (m := re.match(r"groundtruth_rect_(\d+)\.txt", f.name)))
        for target in (targets if targets else [None]):  # [None]: the sequence's one groundtruth_rect.txt
            frames, truth = load_otb(folder, target)
            tracks, _ = run_sequence(frames, truth[0], FollowingSettings(), args.fps)
            ious = overlaps_of(tracks, truth)
            ratio = np.array([t.psr / prev.psr_aver if prev.psr_aver > 0 else np.nan
                              for prev, t in itertools.pairwise(tracks[1:])])
            on, off = ratio[ious[2:] >= 0.5], ratio[ious[2:] < 0.5]
            on, off = on[np.isfinite(on)], off[np.isfinite(off)]
            name = folder.name + (f"-{target}" if target else "")
            occl = ""
            if folder.name == "Jogging" and target == 1:
                window = ratio[OCCLUSION[0] - 3:OCCLUSION[1] - 1]
                occl = " ".join(f"{v:.2f}" for v in window)
            out.write(f"{name:10s} {len(frames):6d}  {q(on, 1)} {q(on, 5)} {q(on, 50)} | {off.size} "
                      f"{q(off, 50)} {q(off, 95)} | {occl}\n")
            write_jsonl(args.out / f"{name}_default.jsonl", tracks)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.experiments", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, helptext in (("jogging", "Jogging target 1, high-confidence update on and off"),
                           ("stats", "PSR / PSR_Aver statistics on every OTB sequence")):
        cmd = sub.add_parser(name, help=helptext)
        cmd.add_argument("--otb", type=Path, required=True, help="sequence folder (jogging) or OTB root (stats)")
        cmd.add_argument("--out", type=Path, default=Path("/tmp/tracker_experiments"), help="output folder")
        cmd.add_argument("--fps", type=float, default=30.0, help="frame rate used for the stamps")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    return jogging(args) if args.command == "jogging" else stats(args)


if __name__ == "__main__":
    raise SystemExit(main())
