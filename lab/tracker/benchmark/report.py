"""Benchmark summary: per-run measures, the Markdown tables and the success plot."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .otb import (
    ERROR_THRESHOLDS,
    IOU_THRESHOLDS,
    PRECISION_PX,
    Target,
    centre_error,
    iou,
    precision_curve,
    success_curve,
)
from .runners import RunResult


@dataclass(frozen=True)
class Summary:
    """Accuracy and speed of one tracker on one target."""

    tracker: str
    target: str
    frames: int
    fps: float
    cpu_fps: float
    auc: float
    precision: float
    mean_iou: float
    curve: np.ndarray  # success rate at each of IOU_THRESHOLDS
    precision_curve: np.ndarray  # precision at each of ERROR_THRESHOLDS
    seconds: float  # wall-clock seconds of init + track, all frames
    cpu_seconds: float
    track_ms: tuple[float, float, float]  # CPU median, p95, max of frames without training
    train_ms: tuple[float, float, float] | None  # same for training frames (ECO only)


def _stats(seconds: np.ndarray) -> tuple[float, float, float]:
    ms = seconds * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 95)), float(ms.max())


def summarise(run: RunResult, target: Target) -> Summary:
    """Measures of ``run`` against the target's ground truth."""
    overlaps = iou(run.boxes, target.truth)
    errors = centre_error(run.boxes, target.truth)
    curve = success_curve(overlaps)
    plain = run.frame_cpu_seconds[~run.training_frames]
    trained = run.frame_cpu_seconds[run.training_frames]
    return Summary(run.tracker, run.target, len(run.boxes), run.fps, run.cpu_fps, float(curve.mean()),
                   float(np.mean(errors <= PRECISION_PX)), float(overlaps.mean()), curve, precision_curve(errors),
                   run.init_seconds + float(run.frame_seconds.sum()),
                   run.init_cpu_seconds + float(run.frame_cpu_seconds.sum()),
                   _stats(plain if len(plain) else run.frame_cpu_seconds), _stats(trained) if len(trained) else None)


def _fmt(stats: tuple[float, float, float] | None) -> str:
    return "–" if stats is None else f"{stats[0]:.1f} / {stats[1]:.1f} / {stats[2]:.1f}"


def pooled_fps(summaries: list[Summary], tracker: str) -> tuple[float, float]:
    """Frames per second of ``tracker`` pooled over all its frames (wall, CPU)."""
    mine = [s for s in summaries if s.tracker == tracker]
    frames = sum(s.frames for s in mine)
    return frames / sum(s.seconds for s in mine), frames / sum(s.cpu_seconds for s in mine)


def markdown_table(summaries: list[Summary]) -> str:
    """Per target and tracker, then per tracker the mean (AUC, precision) and pooled FPS."""
    header = ("| tracker | target | frames | FPS (wall) | FPS (CPU) | success AUC | precision@20px | mean IoU | "
              "CPU ms/frame (median / p95 / max) | CPU ms/training frame (median / p95 / max) |")
    lines = [header, "|---|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for s in summaries:
        lines.append(f"| {s.tracker} | {s.target} | {s.frames} | {s.fps:.1f} | {s.cpu_fps:.1f} | {s.auc:.3f} | "
                     f"{s.precision:.3f} | {s.mean_iou:.3f} | {_fmt(s.track_ms)} | {_fmt(s.train_ms)} |")
    for tracker in dict.fromkeys(s.tracker for s in summaries):
        mine = [s for s in summaries if s.tracker == tracker]
        wall, cpu = pooled_fps(summaries, tracker)
        lines.append(f"| **{tracker}** | **mean of {len(mine)}** (FPS pooled) | {sum(s.frames for s in mine)} | "
                     f"**{wall:.1f}** | **{cpu:.1f}** | **{np.mean([s.auc for s in mine]):.3f}** | "
                     f"{np.mean([s.precision for s in mine]):.3f} | {np.mean([s.mean_iou for s in mine]):.3f} | | |")
    return "\n".join(lines)


def auc_table(summaries: list[Summary]) -> str:
    """Success AUC, one row per tracker and one column per target, then the mean."""
    targets = list(dict.fromkeys(s.target for s in summaries))
    lines = ["| tracker | " + " | ".join(targets) + " | mean |", "|---|" + "---:|" * (len(targets) + 1)]
    for tracker in dict.fromkeys(s.tracker for s in summaries):
        auc = {s.target: s.auc for s in summaries if s.tracker == tracker}
        cells = [f"{auc[t]:.3f}" if t in auc else "–" for t in targets]
        lines.append(f"| {tracker} | " + " | ".join(cells) + f" | {np.mean(list(auc.values())):.3f} |")
    return "\n".join(lines)


def frame_time_table(runs: list[RunResult]) -> str:
    """Per-frame time distribution over all targets (CPU and wall): plain vs training frames."""
    header = ("| tracker: frames | count | CPU median ms | CPU p95 ms | CPU max ms | "
              "wall median ms | wall p95 ms | wall max ms |")
    lines = [header, "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for tracker in dict.fromkeys(r.tracker for r in runs):
        mine = [r for r in runs if r.tracker == tracker]
        cpu = np.concatenate([r.frame_cpu_seconds for r in mine])
        wall = np.concatenate([r.frame_seconds for r in mine])
        trained = np.concatenate([r.training_frames for r in mine])
        groups = [("all tracked frames", np.ones_like(trained))]
        if trained.any():
            groups += [("without training", ~trained), ("training frames", trained)]
        for label, select in groups:
            if not select.any():
                continue
            c, w = _stats(cpu[select]), _stats(wall[select])
            lines.append(f"| {tracker}: {label} | {int(select.sum())} | {c[0]:.2f} | {c[1]:.2f} | {c[2]:.2f} | "
                         f"{w[0]:.2f} | {w[1]:.2f} | {w[2]:.2f} |")
    return "\n".join(lines)


def stage_table(runs: list[RunResult]) -> str:
    """Mean CPU milliseconds per frame in each ECO stage (the tracker's CPU-time stage timers)."""
    eco = [r for r in runs if r.stage_seconds]
    if not eco:
        return ""
    frames = sum(len(r.boxes) for r in eco)
    stages = list(eco[0].stage_seconds)
    totals = {k: sum(r.stage_seconds[k] for r in eco) for k in stages}
    wall = sum(r.init_cpu_seconds + float(r.frame_cpu_seconds.sum()) for r in eco)
    lines = ["| stage | CPU ms / frame | share of CPU time |", "|---|---:|---:|"]
    for k in stages:
        lines.append(f"| {k} | {totals[k] / frames * 1e3:.2f} | {totals[k] / wall:.0%} |")
    rest = wall - sum(totals.values())
    lines.append(f"| other (Python glue, first-frame set-up) | {rest / frames * 1e3:.2f} | {rest / wall:.0%} |")
    return "\n".join(lines)


def _plot(summaries: list[Summary], path: Path, success: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5), dpi=110)
    for tracker in dict.fromkeys(s.tracker for s in summaries):
        mine = [s for s in summaries if s.tracker == tracker]
        if success:
            curve = np.mean([s.curve for s in mine], axis=0)
            ax.plot(IOU_THRESHOLDS, curve, label=f"{tracker} [{curve.mean():.3f}]")
        else:
            curve = np.mean([s.precision_curve for s in mine], axis=0)
            at20 = float(np.interp(PRECISION_PX, ERROR_THRESHOLDS, curve))
            ax.plot(ERROR_THRESHOLDS, curve, label=f"{tracker} [{at20:.3f}]")
    count = len({s.target for s in summaries})
    if success:
        ax.set_xlabel("overlap threshold (IoU)")
        ax.set_ylabel("success rate")
        ax.set_title(f"Success plot, mean of {count} OTB targets (AUC)")
        ax.set_xlim(0, 1)
        ax.legend(loc="lower left")
    else:
        ax.set_xlabel("location error threshold (px)")
        ax.set_ylabel("precision")
        ax.set_title(f"Precision plot, mean of {count} OTB targets (at {PRECISION_PX:.0f} px)")
        ax.set_xlim(0, ERROR_THRESHOLDS[-1])
        ax.legend(loc="lower right")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def success_plot(summaries: list[Summary], path: Path) -> None:
    """Mean success curve per tracker (AUC in the legend), saved as PNG."""
    _plot(summaries, path, success=True)


def precision_plot(summaries: list[Summary], path: Path) -> None:
    """Mean precision curve per tracker (precision at 20 px in the legend), saved as PNG."""
    _plot(summaries, path, success=False)
