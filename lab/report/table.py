"""The metrics as Markdown tables, with the goals checked: one column per run, or one row per run."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from lab.report.metrics import Metrics


def _num(value: float | None, unit: str = "", digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def _events(values: tuple[float | None, ...]) -> str:
    if not values:
        return "none"
    return ", ".join("never" if v is None else f"{v:.2f} s" for v in values)


ROWS: list[tuple[str, Callable[[Metrics], str]]] = [
    ("duration", lambda m: _num(m.duration_s, " s", 1)),
    ("frames / tracks / commands", lambda m: f"{m.frames} / {m.tracks} / {m.commands}"),
    ("command rate (max gap)", lambda m: f"{m.command_rate_hz:.1f} Hz ({_num(m.max_command_gap_s, ' s', 3)})"),
    ("distance error median (goal <= 0.2 m)", lambda m: _num(m.distance_error_median_m, " m")),
    ("distance error median while she is no faster than the base (goal <= 0.2 m)",
     lambda m: _num(m.distance_error_reachable_median_m, " m")),
    ("distance error p95", lambda m: _num(m.distance_error_p95_m, " m")),
    ("distance bias (+ = behind)", lambda m: _num(m.distance_bias_m, " m")),
    ("target in view", lambda m: "n/a" if m.target_in_view_share is None else f"{100 * m.target_in_view_share:.0f} %"),
    ("following a non-target person (must be 0)", lambda m: _num(m.time_following_non_target_s, " s")),
    ("following the background", lambda m: _num(m.time_following_background_s, " s")),
    ("stop after the target vanished (sim time)", lambda m: _events(m.stop_after_vanish_s)),
    ("following again after its return (sim time)", lambda m: _events(m.follow_after_return_s)),
    ("standing while she is in view: total / longest", lambda m: f"{m.standing_in_view_s:.2f} s / "
                                                                 f"{m.longest_standing_in_view_s:.2f} s"),
    ("collisions / contact time (must be 0)",
     lambda m: "n/a" if m.collisions is None else f"{m.collisions} / {_num(m.contact_s, ' s')}"),
    ("closest to an obstacle or bystander (edge to edge)", lambda m: _num(m.min_clearance_m, " m")),
    ("her longest spell out of view", lambda m: _num(m.longest_out_of_view_s, " s", 1)),
    ("of it outside the camera's field of view (the rest hidden inside it)",
     lambda m: _num(m.longest_out_outside_fov_s, " s", 1)),
    ("FollowBench success (no collision, never out of view > 5 s)",
     lambda m: "n/a" if m.followbench_success is None else ("yes" if m.followbench_success else "NO")),
    ("time in her personal zone (0.45-1.2 m)", lambda m: _num(m.personal_zone_s, " s", 1)),
    ("frame-to-command latency median (goal <= 40 ms)", lambda m: _num(m.latency_median_ms, " ms", 1)),
    ("frame-to-command latency p99", lambda m: _num(m.latency_p99_ms, " ms", 1)),
    ("of which track-to-command (motion) median / p99",
     lambda m: f"{_num(m.motion_latency_median_ms, ' ms', 1)} / {_num(m.motion_latency_p99_ms, ' ms', 1)}"),
]


def markdown_table(by_scenario: Mapping[str, Metrics]) -> str:
    names = list(by_scenario)
    lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, cell in ROWS:
        lines.append(f"| {label} | " + " | ".join(cell(by_scenario[n]) for n in names) + " |")
    return "\n".join(lines) + "\n"


def _worst(values: tuple[float | None, ...]) -> str:
    """The slowest of a run's events ("never" if one never happened; "none" without events)."""
    if not values:
        return "none"
    return "never" if any(v is None for v in values) else f"{max(v for v in values if v is not None):.2f}"


RUN_COLUMNS: list[tuple[str, Callable[[Metrics], str]]] = [
    ("on a non-target, s (0)", lambda m: _num(m.time_following_non_target_s)),
    ("collisions / contact, s (0)",
     lambda m: "n/a" if m.collisions is None else f"{m.collisions} / {_num(m.contact_s)}"),
    ("FollowBench", lambda m: "n/a" if m.followbench_success is None else ("yes" if m.followbench_success else "NO")),
    ("distance error median while she is no faster than the base, m (<= 0.2)",
     lambda m: _num(m.distance_error_reachable_median_m)),
    ("slowest stop after she vanished, s (<= 0.5)", lambda m: _worst(m.stop_after_vanish_s)),
    ("slowest following again after her return, s (<= 3)", lambda m: _worst(m.follow_after_return_s)),
    ("her longest spell out of view, s", lambda m: _num(m.longest_out_of_view_s, digits=1)),
    ("frame-to-command latency median, ms (<= 40)", lambda m: _num(m.latency_median_ms, digits=1)),
]


def runs_table(by_run: Mapping[str, Metrics]) -> str:
    """One row per run (many scenarios and seeds), the columns the goals of every scenario judge."""
    lines = ["| run | " + " | ".join(label for label, _ in RUN_COLUMNS) + " |",
             "|---|" + "---|" * len(RUN_COLUMNS)]
    for name, metrics in by_run.items():
        lines.append(f"| {name} | " + " | ".join(cell(metrics) for _, cell in RUN_COLUMNS) + " |")
    return "\n".join(lines) + "\n"
