"""``ros2``: bridge humanfollow to a ROS 2 robot over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds).

Out: motion/cmd_vel -> cmd_vel (Twist or TwistStamped), pose/target -> dynamic_pose (PoseStamped)
and /tf, every Health -> /diagnostics. In: odom (Odometry), a SLAM pose, colour + aligned depth +
CameraInfo -> camera/frame. Every ROS setting is a flag and an HF_ROS2_* environment variable.
"""

from __future__ import annotations

import argparse
import os
import typing
from collections.abc import Mapping

import zenoh

from services.ros2.rejects import RejectTally
from services.ros2.service import Ros2Bridge
from services.ros2.settings import Ros2Settings
from services.ros2.wire import RosWire
from shared.bus import zenoh_config
from shared.runtime import ServiceRuntime
from shared.settings import BusSettings, add_bus_arguments, bus_settings_from_args

ENV_PREFIX = "HF_ROS2_"
TRUE = ("1", "true", "yes", "on")


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ros2", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_bus_arguments(parser)
    group = parser.add_argument_group("ros2", f"ROS 2 side (each flag also reads {ENV_PREFIX}<NAME>)")
    for name, field in Ros2Settings.model_fields.items():
        env = ENV_PREFIX + name.upper()
        help_text = f"{field.description} (default {field.default!r}) [{env}]"
        if field.annotation == tuple[str, ...]:
            group.add_argument(_flag(name), nargs="*", metavar="ENDPOINT", help=help_text)
        elif field.annotation is bool:
            group.add_argument(_flag(name), action=argparse.BooleanOptionalAction, default=None, help=help_text)
        elif typing.get_origin(field.annotation) is typing.Literal:
            group.add_argument(_flag(name), choices=typing.get_args(field.annotation), help=help_text)
        else:
            group.add_argument(_flag(name), type=field.annotation, help=help_text)
    return parser


def ros2_settings_from_args(args: argparse.Namespace, env: Mapping[str, str] | None = None) -> Ros2Settings:
    """Flags first, then ``HF_ROS2_*`` variables, then the defaults."""
    env = os.environ if env is None else env
    values: dict[str, object] = {}
    for name, field in Ros2Settings.model_fields.items():
        flag = getattr(args, name)
        if flag is not None:
            values[name] = tuple(flag) if isinstance(flag, list) else flag
        elif ENV_PREFIX + name.upper() in env:
            raw = env[ENV_PREFIX + name.upper()]
            if field.annotation is bool:
                values[name] = raw.strip().lower() in TRUE
            elif field.annotation == tuple[str, ...]:
                values[name] = tuple(part.strip() for part in raw.split(",") if part.strip())
            else:
                values[name] = raw
    return Ros2Settings.model_validate(values)


def ros_session_config(bus: BusSettings, settings: Ros2Settings) -> zenoh.Config:
    """The ROS side's own session: a client of ``ros_connect`` when given (the robot's router,
    the humanfollow bus elsewhere), else the bus's mode and endpoints without listening (the bus
    session already listens on them)."""
    if settings.ros_connect:
        return zenoh_config(BusSettings(mode="client", connect=settings.ros_connect))
    return zenoh_config(bus.model_copy(update={"listen": ()}))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    settings = ros2_settings_from_args(args)
    bus_settings = bus_settings_from_args(args)
    with ServiceRuntime("ros2", bus_settings) as rt:
        rejects = RejectTally()
        try:
            session = zenoh.open(ros_session_config(bus_settings, settings))
        except zenoh.ZError as error:
            where = settings.ros_connect or bus_settings.connect
            raise SystemExit(f"ros2: cannot open the ROS side's Zenoh session (connect {list(where)}): {error}") \
                from None
        try:
            with RosWire(session, settings, rejects) as wire:
                bridge = Ros2Bridge(settings, wire, rt.bus, rejects, rt.counters)
                bridge.run(rt.stopping, rt.set_state)
        finally:
            session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
