"""A compact per-frame account of a closed-loop run, for failure messages.

CI prints only the assertion, so a failing scenario says frame by frame what the tracker
reported (PL, PSR, PSR_Aver, depth, whether it learned), whom its box lay on according to the
simulator's truth, and what the controller commanded.
"""

from __future__ import annotations

from lab.report.judge import box_subject
from shared.schemas import GroundTruth, TargetTrack, VelocityCommand
from tests.closed_loop.graph import Streams
from tests.closed_loop.image_boxes import track_on_other_person, track_on_target


def _subject(track: TargetTrack, truth: GroundTruth | None) -> str:
    if truth is None:
        return "?"
    visible = box_subject(track, truth)
    if visible is not None:
        return "-" if visible == "background" else visible
    if track_on_target(track, truth):
        return "target"
    return track_on_other_person(track, truth) or "-"


def _line(track: TargetTrack, truth: GroundTruth | None, command: VelocityCommand | None) -> str:
    b = track.box
    visible = "?" if truth is None else f"{truth.visible_fraction:.2f}"
    drive = ("no command" if command is None
             else f"{command.linear:+.2f} m/s {command.angular:+.2f} rad/s {command.reason}")
    return (f"{track.stamp_ns / 1e9:6.2f} s id {track.track_id} PL {track.pl} "
            f"PSR {track.psr:5.1f}/{track.psr_aver:5.1f} "
            f"depth {track.depth_m:5.2f} {'learned' if track.learned else 'frozen '} "
            f"box {b.x:4.0f},{b.y:4.0f} {b.w:3.0f}x{b.h:3.0f} on {_subject(track, truth):8} "
            f"target visible {visible}; {drive}")


def around(streams: Streams, vanished_s: float, before_s: float = 1.0, after_s: float = 3.0) -> str:
    """A titled :func:`timeline` from ``before_s`` before a disappearance to ``after_s`` after it."""
    start, end = vanished_s - before_s, vanished_s + after_s
    return (f"--- frames {start:.2f}-{end:.2f} s (vanished at {vanished_s:.2f} s), every 2nd ---\n"
            + timeline(streams, start, end))


def timeline(streams: Streams, start_s: float, end_s: float, every: int = 2) -> str:
    """Every ``every``-th track stamped in [start_s, end_s] (sim seconds), one line each."""
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    command_at: dict[int, VelocityCommand] = {}
    for _, c in streams.commands:
        command_at.setdefault(c.stamp_ns, c)
    tracks = [t for _, t in streams.tracks if start_s <= t.stamp_ns / 1e9 <= end_s]
    return "\n".join(_line(t, truth_at.get(t.stamp_ns), command_at.get(t.stamp_ns)) for t in tracks[::every])
