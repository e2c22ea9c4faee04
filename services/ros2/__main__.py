"""``ros2``: bridge humanfollow to a ROS 2 robot over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds).

Out: motion/cmd_vel -> cmd_vel (Twist or TwistStamped), pose/target -> dynamic_pose (PoseStamped)
and /tf, every Health -> /diagnostics. In: odom (Odometry), a SLAM pose, colour + aligned depth +
CameraInfo -> camera/frame. Every ROS setting is a flag and an HF_ROS2_* environment variable
(generated from ``Ros2Settings``, see ``shared.cli``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import zenoh

from services.ros2.rejects import RejectTally
from services.ros2.service import Ros2Bridge
from services.ros2.settings import Ros2Settings
from services.ros2.wire import RosWire
from shared.bus import zenoh_config
from shared.endpoints import is_loopback
from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime
from shared.settings import BusSettings


def ros_session_config(bus: BusSettings, settings: Ros2Settings) -> zenoh.Config:
    """The ROS side's own session, in ``ros_mode``: connected to ``ros_connect`` when given (the
    robot's router), else to the bus's endpoints with the bus's configuration file. With nothing
    to connect to it takes the bus's mode. Never the bus's listeners (the bus session listens on
    them); a peer listens on a loopback port of its own (``zenoh_config``), as rmw_zenoh's nodes do."""
    if settings.ros_connect:
        return zenoh_config(BusSettings(mode=ros_mode(settings, settings.ros_connect), connect=settings.ros_connect))
    if bus.connect:
        return zenoh_config(bus.model_copy(update={"mode": ros_mode(settings, bus.connect), "listen": ()}))
    return zenoh_config(bus.model_copy(update={"listen": ()}))


def ros_mode(settings: Ros2Settings, connect: tuple[str, ...]) -> Literal["peer", "client"]:
    """``auto``: a peer when every router endpoint is on this host (the robot's nodes are then
    here too, and reach a peer directly); a client of a remote router (its nodes' loopback
    listeners, which gossip would hand a peer, are not reachable from here)."""
    if settings.ros_mode != "auto":
        return settings.ros_mode
    return "peer" if all(is_loopback(endpoint) for endpoint in connect) else "client"


def _run(rt: ServiceRuntime, settings: Ros2Settings) -> int:
    bus_settings = rt.settings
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


NODE = Node(
    name="ros2", summary="Bridge humanfollow to a ROS 2 robot over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds): "
                         "cmd_vel, dynamic_pose, /tf, /diagnostics out; odom, SLAM pose, camera in.",
    settings=Ros2Settings, run=_run,
    inputs=(Input("cmd_vel", "callback"), Input("target_pose", "callback", optional=True),
            Input("all_health", "callback")),
    outputs=("frames", "odometry", "slam_pose"),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
