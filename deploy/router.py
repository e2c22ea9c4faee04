"""The Zenoh router of a no-Docker deployment: the eclipse-zenoh wheel opened in router mode.

No ``zenohd`` binary can be installed from the package registries, so this small process plays
its part: services run as Zenoh *clients* and connect to it (``--mode client --connect
tcp/127.0.0.1:7447``). In Docker the ``eclipse/zenoh`` image does the same job with the same
``deploy/zenoh/router.json5``.

    python -m deploy.router                                  # tcp/127.0.0.1:7447 (this machine only)
    python -m deploy.router --listen tcp/127.0.0.1:7450      # another port
    python -m deploy.router --config DIR/router/router.json5 --listen tls/0.0.0.0:7447
                        # other machines: the bundle of `python -m deploy.secure init --out DIR`

A listener beyond loopback must be TLS, with user/password authentication and an access control
list (``shared.endpoints.exposure_problems``): the router refuses to start otherwise (exit 2).

It runs until SIGTERM or SIGINT, then closes its session (an open Zenoh session at interpreter
exit can hang the process) and exits 0. Exit code 2 means a bad configuration, 1 that the
session could not be opened (e.g. the port is taken).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Literal

import zenoh
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shared.endpoints import EXPOSURE_HINT, LOOPBACK_LISTEN, exposure_problems
from shared.settings import LOG_LEVEL_ENV

LOG = logging.getLogger("router")

DEFAULT_CONFIG = Path(__file__).with_name("zenoh") / "router.json5"
"""The router configuration shipped with the package (listen tcp/127.0.0.1:7447, no multicast)."""

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class RouterSettings(BaseModel):
    """What the router process needs, read once from the command line in ``main``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    config_file: Path = Field(
        DEFAULT_CONFIG, description="Zenoh json5 configuration file (TLS, auth, ACL live here)"
    )
    listen: tuple[str, ...] = Field(
        (), description="endpoints to listen on; when given they replace listen.endpoints of the file"
    )
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = Field(
        "INFO", description="Python logging level of this process")


class RouterConfigError(ValueError):
    """The configuration file is missing or Zenoh rejects its content."""


def build_config(settings: RouterSettings) -> zenoh.Config:
    """Load the json5 file, force router mode and apply the ``--listen`` override; refuse a
    listener beyond loopback without TLS, passwords and ACL, and default to loopback."""
    if not settings.config_file.is_file():
        raise RouterConfigError(f"router config {settings.config_file} does not exist")
    try:
        config = zenoh.Config.from_file(str(settings.config_file))
        config.insert_json5("mode", json.dumps("router"))
        if settings.listen:
            config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
        elif config.get_json("listen/endpoints") == zenoh.Config().get_json("listen/endpoints"):
            config.insert_json5("listen/endpoints", json.dumps([LOOPBACK_LISTEN["router"]]))
        if json.loads(config.get_json("scouting/multicast/enabled")) is None:  # Zenoh's default: on
            config.insert_json5("scouting/multicast/enabled", "false")
    except zenoh.ZError as error:
        raise RouterConfigError(f"router config {settings.config_file}: {error}") from error
    problems = exposure_problems(
        listen_endpoints(config),
        authenticated=json.loads(config.get_json("transport/auth/usrpwd/dictionary_file")) is not None,
        acl_enabled=json.loads(config.get_json("access_control/enabled")) is True,
        multicast=json.loads(config.get_json("scouting/multicast/enabled")) is not False)
    if problems:
        raise RouterConfigError(f"refusing to listen beyond loopback: {'; '.join(problems)}; {EXPOSURE_HINT}")
    return config


def listen_endpoints(config: zenoh.Config) -> list[str]:
    """The endpoints the router will listen on, as configured (for the start-up log line)."""
    endpoints = json.loads(config.get_json("listen/endpoints"))
    if isinstance(endpoints, dict):  # per-mode form: {router: [...], peer: [...]}
        endpoints = endpoints["router"] if "router" in endpoints else []
    return [str(endpoint) for endpoint in endpoints]


def _log_transport_event(event: zenoh.TransportEvent) -> None:
    transport = event.transport
    change = "connected" if event.kind == zenoh.SampleKind.PUT else "disconnected"
    LOG.info("%s %s %s", transport.whatami, transport.zid, change)


def run(settings: RouterSettings, stop: threading.Event) -> int:
    """Open the router session and keep it until ``stop`` is set; always close it."""
    config = build_config(settings)
    endpoints = listen_endpoints(config)
    try:
        session = zenoh.open(config)
    except zenoh.ZError as error:
        LOG.error("cannot open the router session on %s: %s", endpoints, error)
        return 1
    try:
        listener = session.info.declare_transport_events_listener(_log_transport_event)
        LOG.info("router %s listening on %s (config %s)", session.zid(), ", ".join(endpoints),
                 settings.config_file)
        while not stop.wait(0.5):
            pass
        listener.undeclare()
        LOG.info("stopping")
    finally:
        session.close()
    LOG.info("router session closed")
    return 0


def _install_stop_handlers(stop: threading.Event) -> None:
    def handle(signum: int, _frame: FrameType | None) -> None:
        LOG.info("received %s", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGTERM, handle)
    signal.signal(signal.SIGINT, handle)


def parse_settings(argv: Sequence[str] | None, env: Mapping[str, str] | None = None) -> RouterSettings:
    """Flags first, then the services' ``HF_LOG_LEVEL`` for the level, then defaults."""
    env = os.environ if env is None else env
    parser = argparse.ArgumentParser(prog="router", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                        help=f"Zenoh json5 config file (default: {DEFAULT_CONFIG})")
    parser.add_argument("--listen", nargs="+", default=[], metavar="ENDPOINT",
                        help="listen on these endpoints instead of the file's, e.g. tcp/127.0.0.1:7450")
    parser.add_argument("--log-level", choices=["DEBUG", "INFO", "WARNING", "ERROR"], type=str.upper,
                        help=f"logging level [{LOG_LEVEL_ENV}] (default INFO)")
    args = parser.parse_args(argv)
    values: dict[str, object] = {"config_file": args.config, "listen": tuple(args.listen)}
    if args.log_level is not None:
        values["log_level"] = args.log_level
    elif LOG_LEVEL_ENV in env:
        values["log_level"] = env[LOG_LEVEL_ENV].strip().upper()
    try:
        return RouterSettings.model_validate(values)
    except ValidationError as error:
        parser.error(f"{LOG_LEVEL_ENV}: {error.errors(include_url=False)[0]['msg']}")


def main(argv: Sequence[str] | None = None) -> int:
    settings = parse_settings(argv)
    logging.basicConfig(level=settings.log_level, format=LOG_FORMAT)
    # Zenoh's own (Rust) log goes to stderr; RUST_LOG refines it, warnings and errors by default.
    zenoh.init_log_from_env_or("warn")
    stop = threading.Event()
    _install_stop_handlers(stop)
    try:
        return run(settings, stop)
    except RouterConfigError as error:
        LOG.error("%s", error)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
