"""``motion``: follow the tracked person (TargetTrack -> VelocityCommand)."""

from __future__ import annotations

import argparse

from services.motion.camera_args import add_camera_arguments, camera_from_args
from services.motion.controller import ControllerSettings
from services.motion.core import MotionCore, MotionSettings
from services.motion.service import run_motion
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="motion", description=__doc__)
    add_bus_arguments(parser)
    add_camera_arguments(parser)
    c = ControllerSettings()
    group = parser.add_argument_group("control")
    group.add_argument("--follow-distance", type=float, default=c.follow_distance_m, help="m (default %(default)s)")
    group.add_argument("--max-linear", type=float, default=c.max_linear_mps, help="m/s (default %(default)s)")
    group.add_argument("--max-reverse", type=float, default=c.max_reverse_mps, help="m/s (default %(default)s)")
    group.add_argument("--max-angular", type=float, default=c.max_angular_rps, help="rad/s (default %(default)s)")
    group.add_argument("--linear-accel", type=float, default=c.linear_accel_mps2, help="m/s^2 (default %(default)s)")
    group.add_argument("--linear-decel", type=float, default=c.linear_decel_mps2,
                       help="braking the base manages while following, m/s^2 (default %(default)s)")
    group.add_argument("--min-distance", type=float, default=c.min_distance_m,
                       help="closest approach if the person stops dead, m (default %(default)s)")
    group.add_argument("--reaction-time", type=float, default=c.reaction_time_s,
                       help="person stops -> base brakes, s (default %(default)s)")
    group.add_argument("--brake-decel", type=float, default=c.brake_decel_mps2, help="m/s^2 (default %(default)s)")
    group.add_argument("--stale-after", type=float, default=c.stale_after_s,
                       help="stop when the newest track is older than this, s (default %(default)s)")
    group.add_argument("--feedforward-gain", type=float, default=c.feedforward_gain,
                       help="share of the person's radial speed fed forward, 0 = pure P (default %(default)s)")
    group.add_argument("--feedforward-fall-tau", type=float, default=c.feedforward_fall_tau_s,
                       help="radial speed smoothing while the person slows down, s (default %(default)s)")
    group.add_argument("--turn-feedforward-gain", type=float, default=c.turn_feedforward_gain,
                       help="share of the person's bearing rate fed forward to the turn rate near the image "
                            "edge, 0 = pure P (default %(default)s)")
    group.add_argument("--rate", type=float, default=MotionSettings().rate_hz,
                       help="minimum command rate, Hz (default %(default)s)")
    group.add_argument("--max-rate", type=float, default=MotionSettings().max_rate_hz,
                       help="maximum command rate, Hz: faster tracks wait (default %(default)s)")
    return parser


def settings_from_args(args: argparse.Namespace) -> MotionSettings:
    intrinsics, mount = camera_from_args(args)
    controller = ControllerSettings(
        follow_distance_m=args.follow_distance, max_linear_mps=args.max_linear,
        max_reverse_mps=args.max_reverse, max_angular_rps=args.max_angular,
        linear_accel_mps2=args.linear_accel, brake_decel_mps2=args.brake_decel,
        linear_decel_mps2=args.linear_decel, min_distance_m=args.min_distance, reaction_time_s=args.reaction_time,
        stale_after_s=args.stale_after, feedforward_gain=args.feedforward_gain,
        feedforward_fall_tau_s=args.feedforward_fall_tau, turn_feedforward_gain=args.turn_feedforward_gain,
    )
    return MotionSettings(intrinsics=intrinsics, mount=mount, controller=controller,
                          rate_hz=args.rate, max_rate_hz=args.max_rate)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    settings = settings_from_args(args)
    with ServiceRuntime("motion", bus_settings_from_args(args)) as rt:
        run_motion(MotionCore(settings), rt.bus, rt.stopping, rt.counters)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
