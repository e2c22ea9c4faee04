"""Bus settings shared by every service, and the command-line flags that set them.

Each flag falls back to an environment variable (so compose files and the launcher can set
endpoints without editing commands), then to the default. Settings are read once, in ``main()``.
"""

from __future__ import annotations

import argparse
import logging
import os
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from shared.codec import DEFAULT_MAX_BYTES


class BusSettings(BaseModel):
    """How a service joins the Zenoh network."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    robot_id: str = Field(default="robot1", description="namespace of every key: humanfollow/<robot_id>/...")
    mode: Literal["peer", "client", "router"] | None = Field(
        default=None, description="Zenoh session mode; unset: the config file's mode, else client when "
                                  "connecting without --listen, else peer (see session_mode)")
    listen: tuple[str, ...] = Field(
        default=(), description="endpoints to listen on; unset: a peer or router listens on loopback only")
    connect: tuple[str, ...] = Field(default=(), description="endpoints to connect to (router or peers)")
    multicast_scouting: bool = Field(
        default=False, description="discover peers by UDP multicast (refused without passwords and ACL)")
    zenoh_config: Path | None = Field(
        default=None, description="Zenoh json5 file applied first (TLS, auth, ACL); flags override it")
    max_message_bytes: int = Field(default=DEFAULT_MAX_BYTES, gt=0, description="larger payloads are rejected")
    log_level: str = Field(default="INFO", description="Python logging level")

    @model_validator(mode="after")
    def _clients_do_not_listen(self) -> BusSettings:
        if self.mode == "client" and self.listen:
            raise ValueError("a client never listens: drop --listen, or run as --mode peer")
        return self

    def session_mode(self, file_mode: str | None, connects: bool) -> str:
        """The mode the session opens in: the explicit setting, else the config file's, else
        ``client`` when it connects somewhere (so it opens no listener), else ``peer``."""
        if self.mode is not None:
            return self.mode
        if file_mode is not None:
            return file_mode
        return "client" if connects and not self.listen else "peer"


LOG_LEVEL_ENV = "HF_LOG_LEVEL"
"""Also read by the router (``deploy.router``), which has no bus flags of its own."""

_ENV = {
    "robot_id": "HF_ROBOT_ID",
    "mode": "HF_ZENOH_MODE",
    "listen": "HF_ZENOH_LISTEN",
    "connect": "HF_ZENOH_CONNECT",
    "zenoh_config": "HF_ZENOH_CONFIG",
    "multicast_scouting": "HF_ZENOH_MULTICAST",
    "log_level": LOG_LEVEL_ENV,
}


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bus flags (``--robot-id``, ``--mode``, ``--listen``, ``--connect`` …) to a parser."""
    group = parser.add_argument_group("bus", "Zenoh network (each flag also reads the HF_* env variable)")
    group.add_argument("--robot-id", help=f"robot namespace [{_ENV['robot_id']}]")
    group.add_argument("--mode", choices=("peer", "client", "router"),
                       help=f"[{_ENV['mode']}] (default: client with --connect, else peer)")
    group.add_argument("--listen", nargs="*", metavar="ENDPOINT", help=f"[{_ENV['listen']}, comma separated]")
    group.add_argument("--connect", nargs="*", metavar="ENDPOINT", help=f"[{_ENV['connect']}, comma separated]")
    group.add_argument("--zenoh-config", type=Path, metavar="FILE", help=f"json5 config [{_ENV['zenoh_config']}]")
    group.add_argument("--multicast-scouting", action="store_true", default=None,
                       help=f"enable multicast discovery; it answers on every interface, so it needs "
                            f"passwords and an ACL in --zenoh-config [{_ENV['multicast_scouting']}=1]")
    group.add_argument("--log-level", help=f"DEBUG, INFO, WARNING … [{_ENV['log_level']}]")


def _split(value: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in value.split(",") if part.strip())


def bus_settings_from_args(args: argparse.Namespace, env: Mapping[str, str] | None = None) -> BusSettings:
    """Flags first, then ``HF_*`` environment variables, then defaults."""
    env = os.environ if env is None else env
    values: dict[str, object] = {}
    flags = {
        "robot_id": args.robot_id, "mode": args.mode, "zenoh_config": args.zenoh_config,
        "log_level": args.log_level, "multicast_scouting": args.multicast_scouting,
        "listen": tuple(args.listen) if args.listen is not None else None,
        "connect": tuple(args.connect) if args.connect is not None else None,
    }
    for name, flag in flags.items():
        if flag is not None:
            values[name] = flag
        elif _ENV[name] in env:
            raw = env[_ENV[name]]
            if name in ("listen", "connect"):
                values[name] = _split(raw)
            elif name == "multicast_scouting":
                values[name] = raw.strip().lower() in ("1", "true", "yes", "on")
            else:
                values[name] = raw
    return BusSettings.model_validate(values)


def configure_logging(level: str, service: str) -> None:
    """One log format for every service: time, service, level, logger, message."""
    logging.basicConfig(
        level=level.upper(),
        format=f"%(asctime)s {service} %(levelname)s %(name)s: %(message)s",
        force=True,
    )


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port nothing listens on right now (for a test's or a benchmark's own endpoint)."""
    with socket.socket() as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]
