"""The paper's Fig. 7 from a recording of ``TargetTrack`` messages.

    python -m lab.tracker.indicators RECORDING.mcap --out indicators.png [--x frame]

Four curves against time (or frame number): (a) PSR_Aver, (b) PSR, (c) target depth (-1 when
invalid or the source has no depth), (d) PL. The frames where PL changed are printed as text,
and re-initialisations (a new ``track_id``) are marked on every panel.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from pydantic import BaseModel, ConfigDict

from lab.tracker.results_io import read_messages
from shared.schemas import TargetTrack

log = logging.getLogger("humanfollow.tracker.indicators")


class PLChange(BaseModel):
    """PL moved from ``before`` to ``after`` on frame ``frame_seq``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    frame_seq: int
    time_s: float
    before: int
    after: int
    track_id: int


def pl_changes(tracks: Sequence[TargetTrack]) -> list[PLChange]:
    """Every PL transition, including a reset to 0 by a re-initialisation (new track id)."""
    changes: list[PLChange] = []
    if not tracks:
        return changes
    t0 = tracks[0].stamp_ns
    for previous, current in itertools.pairwise(tracks):
        if current.pl != previous.pl:
            changes.append(PLChange(frame_seq=current.frame_seq, time_s=(current.stamp_ns - t0) / 1e9,
                                    before=previous.pl, after=current.pl, track_id=current.track_id))
    return changes


def describe(changes: Sequence[PLChange]) -> str:
    """The transitions as text, one a line."""
    if not changes:
        return "PL never changed"
    return "\n".join(f"frame {c.frame_seq} (t={c.time_s:.2f} s, track {c.track_id}): "
                     f"PL {c.before} -> {c.after}" for c in changes)


def plot_indicators(tracks: Sequence[TargetTrack], out: Path, title: str = "",
                    x_axis: Literal["time", "frame"] = "time") -> None:
    """Write the four-panel PNG."""
    if not tracks:
        raise ValueError("no TargetTrack messages to plot")
    t0 = tracks[0].stamp_ns
    xs = [t.frame_seq if x_axis == "frame" else (t.stamp_ns - t0) / 1e9 for t in tracks]
    reinits = [x for x, prev, cur in zip(xs[1:], tracks, tracks[1:]) if cur.track_id != prev.track_id]
    nan = float("nan")
    # an init frame has no response map yet (PSR_Aver 0): left out of the PSR curves
    psr_aver = [nan if t.psr_aver <= 0 else t.psr_aver for t in tracks]
    psr = [nan if t.psr_aver <= 0 else t.psr for t in tracks]
    panels: list[tuple[str, Sequence[float], str]] = [
        ("a  PSR_Aver", psr_aver, "tab:blue"),
        ("b  PSR", psr, "tab:orange"),
        ("c  depth [m]", [t.depth_m for t in tracks], "tab:green"),
        ("d  PL", [t.pl for t in tracks], "tab:red"),
    ]
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for ax, (label, ys, colour) in zip(axes, panels):
        if label.endswith("PL"):
            ax.step(xs, ys, where="post", color=colour)
            ax.set_yticks([0, 1, 2])
            ax.set_ylim(-0.2, 2.2)
        else:
            ax.plot(xs, ys, color=colour, linewidth=1.0)
        if label.startswith("c"):
            ax.set_ylim(-1.5, max(5.0, max(ys) + 0.5))
        for x in reinits:
            ax.axvline(x, color="grey", linestyle="--", linewidth=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].plot(xs, psr_aver, color="tab:blue", linewidth=0.8, alpha=0.5,
                 label="PSR_Aver")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("frame" if x_axis == "frame" else "time [s]")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.indicators", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path, help=".mcap (recorder) or .jsonl (experiments)")
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    parser.add_argument("--x", choices=("time", "frame"), default="time", help="horizontal axis")
    parser.add_argument("--title", default="", help="figure title")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        tracks = read_messages(args.recording, TargetTrack)
    except (OSError, ValueError) as error:
        log.error("cannot read %s: %s", args.recording, error)
        return 1
    if not tracks:
        log.error("%s holds no target_track messages", args.recording)
        return 1
    plot_indicators(tracks, args.out, args.title or args.recording.name, args.x)
    sys.stdout.write(f"{len(tracks)} tracks -> {args.out}\n{describe(pl_changes(tracks))}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
