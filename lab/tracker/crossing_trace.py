"""Frame by frame through a person passing in front: what the tracker saw and why PL changed.

    ./run demo --scenario lookalike_crossing --seed 3 --report /tmp/lc3
    python -m lab.tracker.crossing_trace /tmp/lc3/lookalike_crossing/recording.mcap [--around 1.0]

Reads a closed-loop recording (frames, ground truth, tracks, commands), finds the first track
whose box centre lies on a bystander's visible pixels (``lab.report.judge.box_subject``), and
prints the recorded tracks around it (PL, PSR / PSR_Aver, depth, learned, on whom, the command),
then replays the tracker offline on the recorded frames from the run's own start box and prints,
per frame, what the credibility core decided from: low / jumped depth, the motion-consistency
innovation in sigmas (bearing, depth), the share of the box a nearer surface covers and whether
that made the sighting suspicious, and the share of its central region one covers (and how much
that rose within ``centre_window_s``). The replay starts from the recorded init and runs the
current code, so it is close to, not bit-identical with, the run (the count of frames whose PL
or PSR differ from the recording is printed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lab.report.judge import box_subject
from lab.report.loading import load_streams
from services.tracker import credibility_motion
from services.tracker.credibility_motion import ConsistencyVerdict, MotionConsistency, Sighting
from services.tracker.following import Following, FollowingSettings
from shared.recording.mcapfile import RecordingReader
from shared.schemas import GroundTruth, RGBDFrame, TargetTrack, VelocityCommand

_seen: dict[float, tuple[Sighting, ConsistencyVerdict]] = {}
_check = MotionConsistency.check


def _recording_check(self: MotionConsistency, sighting: Sighting, stamp_s: float) -> ConsistencyVerdict:
    verdict = _check(self, sighting, stamp_s)
    _seen[stamp_s] = (sighting, verdict)
    return verdict


def _line(track: TargetTrack, truth: GroundTruth | None, command: VelocityCommand | None) -> str:
    drive = "" if command is None else f"{command.linear:+.2f} m/s {command.angular:+.2f} rad/s {command.reason}"
    seen = -1.0 if truth is None else truth.visible_fraction
    return (f"{track.stamp_ns / 1e9:6.3f} s frame {track.frame_seq} PL {track.pl} PSR {track.psr:5.1f}/"
            f"{track.psr_aver:5.1f} depth {track.depth_m:5.2f} {'learned' if track.learned else 'frozen '} "
            f"on {box_subject(track, truth) or '?':10} her visible {seen:.2f}; {drive}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", type=Path)
    parser.add_argument("--around", type=float, default=1.0, help="seconds before and after the first box on her")
    args = parser.parse_args(argv)
    streams = load_streams(args.recording)
    truth = {r.msg.stamp_ns: r.msg for r in streams.truth}
    tracks = [r.msg for r in streams.tracks]
    commands: dict[int, VelocityCommand] = {}
    for r in streams.commands:
        commands.setdefault(r.msg.stamp_ns, r.msg)
    on_other = [t for t in tracks if box_subject(t, truth.get(t.stamp_ns)) not in (None, "target", "background")]
    if not on_other:
        print("no track's box lay on anyone but her")
        return 1
    first = on_other[0].stamp_ns
    left = next((t.stamp_ns for t in tracks if t.stamp_ns >= first and t.pl != 0), None)
    print(f"first box on someone else at {first / 1e9:.3f} s; PL left 0 "
          f"{'never' if left is None else f'{(left - first) / 1e9:.3f} s later'}; {len(on_other)} tracks on others, "
          f"{sum(t.learned for t in on_other)} learned")
    lo, hi = first - args.around * 1e9, first + args.around * 1e9
    window = [t for t in tracks if lo <= t.stamp_ns <= hi]
    for t in window:
        print(_line(t, truth.get(t.stamp_ns), commands.get(t.stamp_ns)))
    print("--- offline replay (current code) ---")
    _replay(args.recording, {t.frame_seq: t for t in tracks}, lo / 1e9, hi / 1e9)
    return 0


def _replay(path: Path, recorded: dict[int, TargetTrack], lo_s: float, hi_s: float) -> None:
    credibility_motion.MotionConsistency.check = _recording_check  # type: ignore[method-assign]
    following = Following(FollowingSettings())
    start, differ = min(recorded), 0
    for item in RecordingReader(path):
        if item.schema_name != "rgbd_frame":
            continue
        frame = item.decode(RGBDFrame)
        track = recorded.get(frame.seq)
        if track is None or (frame.seq == start and following.active):
            continue
        if frame.seq == start:
            b = track.box
            following.start(frame.rgb, (b.x, b.y, b.w, b.h), frame.depth, frame.intrinsics.depth_scale)
            continue
        t = frame.stamp_ns / 1e9
        verdict = following.step(frame.rgb, t, frame.depth, frame.intrinsics.depth_scale,
                                 (frame.intrinsics.fx, frame.intrinsics.cx))
        a = verdict.assessment
        differ += a.pl != track.pl or abs(a.psr - track.psr) > 0.05
        if t > hi_s:
            break
        if t < lo_s:
            continue
        seen = _seen.get(t)
        motion = "" if seen is None else (
            f"innovation {seen[1].bearing_sigmas:4.1f} / {seen[1].depth_sigmas:4.1f} sigma, nearer surface "
            f"{seen[0].foreground:.2f} of the box{' SUSPICIOUS' if seen[1].suspicious else ''}, "
            f"{seen[0].centre_foreground:.2f} of its centre (+{seen[1].centre_rise:.2f})"
            f"{'' if seen[1].consistent else ' INCONSISTENT'}")
        print(f"{t:6.3f} s frame {frame.seq} PL {a.pl} (run: {track.pl}) PSR {a.psr:5.1f}/{a.psr_aver:5.1f} "
              f"low {a.low:d} depth {verdict.depth_m:5.2f} jumped {a.depth_jumped:d} learned {verdict.learned:d} "
              f"{motion}")
    print(f"frames whose PL or PSR differ from the run: {differ}")


if __name__ == "__main__":
    raise SystemExit(main())
