"""Command line of the simulator.

    python -m services.sim --scenario short_disappearance --seed 1 [--realtime|--fast|--lockstep]
                           [--duration S] [--open-loop] [--contact-sheet out.png] [--video out.mp4]
    python -m services.sim render SCENARIO --out file.mcap [--seed 1] [--duration S] [--compress]
    python -m services.sim watch SCENARIO [--contact-sheet out.png] [--video out.mp4]  (no bus)
    python -m services.sim list
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import pydantic

from services.sim.camera import CameraSettings
from services.sim.scenarios import ALL_SCENARIOS
from services.sim.service import SimServiceSettings, Watchers, run
from services.sim.simulation import SimSettings, Simulation
from shared.keys import Keys
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args

log = logging.getLogger("humanfollow.sim")


def _service_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sim", description="Simulated RGB-D camera, people and robot base.")
    parser.add_argument("--scenario", default="short_disappearance", choices=sorted(ALL_SCENARIOS))
    parser.add_argument("--seed", type=int, default=1, help="seed of everything random")
    # not mutually exclusive: the last pacing flag wins, so a launcher can override a profile's
    pacing = parser.add_argument_group("pacing", "the last of these flags wins")
    pacing.add_argument("--realtime", dest="pacing", action="store_const", const="realtime",
                        help="sim time follows the wall clock (default)")
    pacing.add_argument("--fast", dest="pacing", action="store_const", const="fast", help="as fast as possible")
    pacing.add_argument("--lockstep", dest="pacing", action="store_const", const="lockstep",
                        help="wait for the tracker's result of each frame (deterministic closed loop)")
    parser.set_defaults(pacing="realtime")
    parser.add_argument("--duration", type=float, help="sim seconds (default: the scenario's length)")
    parser.add_argument("--open-loop", action="store_true", help="robot driven by the truth follower")
    parser.add_argument("--lockstep-timeout", type=float, default=2.0, help="seconds to wait for a track")
    parser.add_argument("--contact-sheet", type=Path, help="write one tile per second to this PNG")
    parser.add_argument("--video", type=Path, help="write an MP4 (mp4v) of what the camera saw")
    _add_camera_arguments(parser)
    add_bus_arguments(parser)
    return parser


def _add_camera_arguments(parser: argparse.ArgumentParser) -> None:
    defaults = CameraSettings()
    parser.add_argument("--camera-height", type=float, default=defaults.mount_height_m,
                        help="optical centre above the floor, m")
    parser.add_argument("--camera-pitch", type=float, default=defaults.pitch_deg,
                        help="camera tilt in degrees, positive looks up")


def _sim_settings(args: argparse.Namespace) -> SimSettings:
    try:
        camera = CameraSettings(mount_height_m=args.camera_height, pitch_deg=args.camera_pitch)
    except pydantic.ValidationError as error:
        raise SystemExit(f"sim: invalid camera settings: {error}") from None
    return SimSettings(camera=camera)


def _render(argv: list[str]) -> int:
    from services.sim.recording import render_to_mcap

    parser = argparse.ArgumentParser(prog="sim render",
                                     description="Render a scenario open-loop into an MCAP file.")
    parser.add_argument("scenario", choices=sorted(ALL_SCENARIOS))
    parser.add_argument("--out", type=Path, required=True, help="MCAP file to write")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, help="sim seconds (default: the scenario's length)")
    parser.add_argument("--robot-id", default="robot1", help="namespace of the recorded keys")
    parser.add_argument("--compress", action="store_true", help="JPEG colour and zstd depth (smaller, lossy)")
    _add_camera_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s sim %(levelname)s %(message)s")
    count = render_to_mcap(args.scenario, args.seed, args.out, _sim_settings(args), Keys(args.robot_id),
                           args.duration, args.compress)
    log.info("wrote %d messages to %s", count, args.out)
    return 0


def _watch(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="sim watch",
                                     description="Render a scenario open-loop to a contact sheet/video, no bus.")
    parser.add_argument("scenario", choices=sorted(ALL_SCENARIOS))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, help="sim seconds (default: the scenario's length)")
    parser.add_argument("--contact-sheet", type=Path, help="PNG, one tile per second")
    parser.add_argument("--video", type=Path, help="MP4 (mp4v)")
    _add_camera_arguments(parser)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s sim %(levelname)s %(message)s")
    if args.contact_sheet is None and args.video is None:
        parser.error("give --contact-sheet and/or --video")
    settings = SimServiceSettings(scenario=args.scenario, seed=args.seed, contact_sheet=args.contact_sheet,
                                  video=args.video, open_loop=True, sim=_sim_settings(args))
    sim = Simulation(ALL_SCENARIOS[args.scenario], args.seed, settings.sim)
    frames = sim.frame_count if args.duration is None else int(round(args.duration * settings.sim.fps))
    watchers = Watchers(settings)
    try:
        for step in sim.run(frames):
            watchers.add(step)
    finally:
        watchers.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["render"]:
        return _render(argv[1:])
    if argv[:1] == ["watch"]:
        return _watch(argv[1:])
    if argv[:1] == ["list"]:
        for name, scenario in ALL_SCENARIOS.items():
            print(f"{name:22s} {scenario.duration_s:5.1f} s  {scenario.description}")  # noqa: T201 - CLI output
        return 0
    args = _service_parser().parse_args(argv)
    settings = SimServiceSettings(scenario=args.scenario, seed=args.seed, pacing=args.pacing,
                                  duration_s=args.duration, open_loop=args.open_loop,
                                  lockstep_timeout_s=args.lockstep_timeout,
                                  contact_sheet=args.contact_sheet, video=args.video, sim=_sim_settings(args))
    with ServiceRuntime("sim", bus_settings_from_args(args)) as rt:
        run(rt.bus, settings, rt.stopping, rt.counters)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
