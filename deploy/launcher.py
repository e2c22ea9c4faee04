"""``humanfollow``: run the system as plain OS processes, no Docker.

    humanfollow up sim                       # router + the sim profile of deploy/profiles.yaml
    humanfollow up replay --param recording=runs/walk.mcap
    humanfollow up robot --set tracker.log-level=DEBUG --skip monitor
    humanfollow up sim --secure DIR          # TLS, one credential per service, the ACL: the
                                             # bundle of `python -m deploy.secure init --out DIR`
    humanfollow up robot --secure DIR --bind 0.0.0.0   # other machines may join (only with --secure)
    humanfollow profiles                     # what each profile runs
    humanfollow show sim                     # the exact commands and environment of a profile

``up`` starts the Zenoh router (``python -m deploy.router``), waits until its port accepts
connections, then starts the profile's services as ``python -m services.<name> <args>`` with
``HF_ZENOH_MODE=client``, ``HF_ZENOH_CONNECT=tcp/127.0.0.1:<port>`` and ``HF_ROBOT_ID`` in
their environment. With ``--secure DIR`` the router runs ``DIR/router/router.json5`` on a TLS
endpoint and each service gets its own role's ``DIR/<service>/<service>.json5`` as
``HF_ZENOH_CONFIG`` (its certificate and password, nobody else's); ``--bind`` beyond loopback
is refused without it. Logs are interleaved with a ``[service]`` prefix; a crashed service is
restarted with back-off, and one that hangs (its ``Health`` stops, or its progress stalls
while its inputs flow: ``shared.watchdog``) is SIGKILLed and restarted at once; Ctrl-C or
SIGTERM stops everything (SIGTERM, then SIGKILL after ``--grace``). Exit code: 0 after a
requested stop or a clean end (a service with
``ends_launch``), 1 when a service keeps failing or the router does not come up, 2 for a bad
profile or arguments.

More subcommands register through ``SUBCOMMANDS`` (name -> (add_arguments, run)).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import shlex
import signal
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from deploy.profiles import (
    DEFAULT_PROFILES,
    ProcessSpec,
    ProfileError,
    ProfileFile,
    RestartPolicy,
    customise,
    get_profile,
    load_profiles,
    resolve,
)
from deploy.readiness import health_feed, wait_until_alive
from deploy.router import DEFAULT_CONFIG as DEFAULT_ROUTER_CONFIG
from deploy.secure.bundle import router_config_path, service_config_path
from deploy.secure.roles import CLIENT_ROLES
from deploy.supervisor import Output, OutputHandler, Supervisor, wait_for_port
from shared.settings import BusSettings
from shared.watchdog import Watchdog, WatchdogSettings

LOG = logging.getLogger("launcher")

READINESS_ROLE = "monitor"
"""In a secure deployment the launcher asks who is alive with the monitor's credential."""


class LaunchSettings(BaseModel):
    """Everything ``up`` needs, read once from the command line."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    profile: str = Field(description="profile name in the profile file")
    profiles_file: Path = Field(DEFAULT_PROFILES, description="the YAML file of profiles")
    port: int = Field(7447, ge=1, le=65535, description="TCP port of the router")
    bind: str = Field("127.0.0.1", description="address the router listens on (0.0.0.0: every interface)")
    router_config: Path = Field(DEFAULT_ROUTER_CONFIG, description="Zenoh json5 file of the router")
    transport: Literal["tcp", "tls"] = Field(
        "tcp", description="protocol of the router endpoint; tls needs certificates in the configs")
    service_config: Path | None = Field(
        None, description="Zenoh json5 file every service applies first (HF_ZENOH_CONFIG)")
    robot_id: str = Field("robot1", description="HF_ROBOT_ID given to every service")
    connect: str | None = Field(
        None, description="endpoint of the external router of a profile with router: external "
                          "(default: tcp/127.0.0.1:<port>)")
    grace_s: float = Field(5.0, gt=0, description="SIGTERM-to-SIGKILL delay when stopping")
    router_timeout_s: float = Field(15.0, gt=0, description="how long to wait for the router port")
    ready_timeout_s: float = Field(
        30.0, gt=0, description="how long the source waits for the other services' liveliness")
    params: tuple[str, ...] = Field((), description="NAME=VALUE for the profile's ${params}")
    sets: tuple[str, ...] = Field((), description="SERVICE.FLAG=VALUE argument overrides")
    extras: tuple[str, ...] = Field((), description='SERVICE="ARGS" appended arguments')
    skip: tuple[str, ...] = Field((), description="services of the profile not to start")
    watchdog: bool = Field(True, description="restart services that hang (from their Health)")
    watchdog_settings: WatchdogSettings = Field(WatchdogSettings(), description="when a service hangs")
    secure: Path | None = Field(
        None, description="bundle of `python -m deploy.secure init`: TLS, per-service credentials, ACL")

    @model_validator(mode="after")
    def _secure_across_machines(self) -> LaunchSettings:
        if self.bind not in LOOPBACK_BINDS and self.secure is None:
            raise ValueError(f"--bind {self.bind} lets other machines in: that needs --secure DIR "
                             f"(TLS and per-service credentials; python -m deploy.secure init --out DIR)")
        if self.secure is None:
            return self
        for needed in (router_config_path(self.secure), service_config_path(self.secure, READINESS_ROLE)):
            if not needed.is_file():
                raise ValueError(f"--secure {self.secure}: no {needed} "
                                 "(make the bundle with python -m deploy.secure init --out DIR)")
        if f'"humanfollow/{self.robot_id}/' not in router_config_path(self.secure).read_text():
            raise ValueError(f"--secure {self.secure} is not a bundle of robot {self.robot_id!r} "
                             "(python -m deploy.secure init --robot-id ...)")
        return self

    @property
    def protocol(self) -> str:
        return "tls" if self.secure is not None else self.transport

    @property
    def router_file(self) -> Path:
        return router_config_path(self.secure) if self.secure is not None else self.router_config

    def service_file(self, service: str) -> Path | None:
        """The Zenoh config a service runs with: its own role's in a secure bundle."""
        if self.secure is None:
            return self.service_config
        path = service_config_path(self.secure, service)
        if not path.is_file():
            raise ProfileError(f"--secure {self.secure}: no credential for service {service!r} "
                               f"({path}); roles: {', '.join(CLIENT_ROLES)}")
        return path


WILDCARD_OR_LOOPBACK = ("0.0.0.0", "::", "127.0.0.1", "localhost")
LOOPBACK_BINDS = ("127.0.0.1", "::1", "localhost")


def router_host(settings: LaunchSettings) -> str:
    """Where the services reach the router: loopback, unless it listens on one address only."""
    if settings.bind not in WILDCARD_OR_LOOPBACK:
        return settings.bind
    # A TLS certificate names a host, not an address: connect to localhost then.
    return "localhost" if settings.protocol == "tls" else "127.0.0.1"


def port_is_free(host: str, port: int) -> bool:
    """Nothing listens on ``host:port`` (else our probe would find someone else's router)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def router_endpoint(settings: LaunchSettings) -> str:
    return f"{settings.protocol}/{router_host(settings)}:{settings.port}"


def bus_environment(settings: LaunchSettings, service: str | None = None) -> dict[str, str]:
    """The HF_* variables through which a service finds the router (see shared.settings)."""
    env = {"HF_ZENOH_MODE": "client", "HF_ZENOH_CONNECT": settings.connect or router_endpoint(settings),
           "HF_ROBOT_ID": settings.robot_id}
    config = settings.service_file(service) if service is not None else settings.service_config
    if config is not None:
        env["HF_ZENOH_CONFIG"] = str(config.resolve())
    return env


def router_process(settings: LaunchSettings) -> ProcessSpec:
    return ProcessSpec(
        name="router", restart="on-failure",
        argv=(sys.executable, "-m", "deploy.router", "--config", str(settings.router_file),
              "--listen", f"{settings.protocol}/{settings.bind}:{settings.port}"))


def readiness_bus(settings: LaunchSettings) -> BusSettings:
    """The launcher's own short session (who is alive): the monitor's credential when secure."""
    config = settings.service_file(READINESS_ROLE) if settings.secure is not None else settings.service_config
    connect = settings.connect or router_endpoint(settings)
    return BusSettings(mode="client", robot_id=settings.robot_id, connect=(connect,), zenoh_config=config)


def plan(settings: LaunchSettings, profiles: ProfileFile) -> list[ProcessSpec]:
    """Router first (unless the profile's router is external), then the profile's services in order."""
    profile = customise(get_profile(profiles, settings.profile), sets=settings.sets,
                        extras=settings.extras, skip=settings.skip)
    services = resolve(profile, python=sys.executable, params=settings.params,
                       bus_env=bus_environment(settings))
    if settings.secure is not None:  # each service with its own credential, nobody else's
        services = [spec.model_copy(update={"env": {**spec.env, **bus_environment(settings, spec.name)}})
                    if spec.env.get("HF_ZENOH_CONNECT") else spec for spec in services]
    return services if profile.router == "external" else [router_process(settings), *services]


def _endpoint_address(endpoint: str) -> tuple[str, int]:
    """``tcp/192.168.1.5:7447`` -> ("192.168.1.5", 7447); ``[::1]`` brackets dropped."""
    address = endpoint.split("/", 1)[-1].split("#", 1)[0]
    host, _, port = address.rpartition(":")
    return host.strip("[]"), int(port)


def _wait_external_router(settings: LaunchSettings) -> bool:
    endpoint = bus_environment(settings)["HF_ZENOH_CONNECT"]
    host, port = _endpoint_address(endpoint)
    LOG.info("profile %s: joining the router at %s", settings.profile, endpoint)
    if wait_for_port(host, port, settings.router_timeout_s):
        return True
    LOG.error("no router accepts connections at %s within %.0f s (on a ROS 2 robot: "
              "ros2 run rmw_zenoh_cpp rmw_zenohd)", endpoint, settings.router_timeout_s)
    return False


def launch(settings: LaunchSettings, processes: Sequence[ProcessSpec], policy: RestartPolicy,
           stop: threading.Event, output: Output, *, own_router: bool = True) -> int:
    """Start the router (first process) and wait for its port, or wait for the external router's;
    then start the services and supervise."""
    watchdog = Watchdog(settings.watchdog_settings) if settings.watchdog else None
    supervisor = Supervisor(processes, policy, output, grace_s=settings.grace_s, watchdog=watchdog)
    if not own_router:
        return _start_services(settings, supervisor, supervisor.children, stop, watchdog) \
            if _wait_external_router(settings) else 1
    router, *services = supervisor.children
    if not port_is_free(settings.bind, settings.port):
        LOG.error("port %d is already in use on %s: another router? choose one with --port",
                  settings.port, settings.bind)
        return 1
    LOG.info("profile %s: router on port %d, then %s", settings.profile, settings.port,
             ", ".join(child.spec.name for child in services))
    probe_host = "127.0.0.1" if settings.bind in WILDCARD_OR_LOOPBACK else settings.bind
    if not supervisor.start(router) or not wait_for_port(
            probe_host, settings.port, settings.router_timeout_s, alive=router):
        LOG.error("the router did not accept connections on port %d within %.0f s",
                  settings.port, settings.router_timeout_s)
        supervisor.stop_all()
        return 1
    return _start_services(settings, supervisor, services, stop, watchdog)


def _start_services(settings: LaunchSettings, supervisor: Supervisor, services: Sequence[Any],
                    stop: threading.Event, watchdog: Watchdog | None) -> int:
    bus = readiness_bus(settings)
    with health_feed(bus, watchdog) if watchdog is not None else contextlib.nullcontext():
        for child in services:
            if stop.is_set():
                break
            if child.spec.ends_launch:
                others = [c.spec.name for c in services if c is not child and c.process is not None]
                if wait_until_alive(bus, others, settings.ready_timeout_s, stop):
                    LOG.info("%s are up: starting %s", ", ".join(others), child.spec.name)
            if not supervisor.start(child):
                supervisor.stop_all()
                return 1
        return supervisor.run(stop)


def _install_stop_handlers(stop: threading.Event) -> None:
    def handle(signum: int, _frame: FrameType | None) -> None:
        LOG.info("received %s: stopping everything", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGTERM, handle)
    signal.signal(signal.SIGINT, handle)


# --- subcommands ---------------------------------------------------------------------------------
def _add_profiles_file(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profiles", type=Path, default=DEFAULT_PROFILES, metavar="FILE",
                        help=f"profile file (default {DEFAULT_PROFILES})")


def _add_up_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("profile", help="profile to run, e.g. sim, replay, robot")
    _add_profiles_file(parser)
    parser.add_argument("--port", type=int, default=7447, help="router TCP port (default 7447)")
    parser.add_argument("--bind", default="127.0.0.1",
                        help="router listen address (default 127.0.0.1; 0.0.0.0 for other hosts, with --secure)")
    parser.add_argument("--secure", type=Path, default=None, metavar="DIR",
                        help="TLS + per-service credentials + ACL from `python -m deploy.secure init --out DIR`")
    parser.add_argument("--router-config", type=Path, default=DEFAULT_ROUTER_CONFIG, metavar="FILE",
                        help="Zenoh json5 file of the router (TLS, auth, ACL)")
    parser.add_argument("--transport", choices=["tcp", "tls"], default="tcp",
                        help="router endpoint protocol (tls: give configs with certificates)")
    parser.add_argument("--service-config", type=Path, default=None, metavar="FILE",
                        help="Zenoh json5 file for every service (HF_ZENOH_CONFIG)")
    parser.add_argument("--robot-id", default="robot1", help="robot namespace (HF_ROBOT_ID)")
    parser.add_argument("--connect", default=None, metavar="ENDPOINT",
                        help="the router of a profile with router: external, e.g. the robot's rmw_zenohd "
                             "(default tcp/127.0.0.1:<port>)")
    parser.add_argument("--grace", type=float, default=5.0, metavar="SECONDS",
                        help="SIGTERM-to-SIGKILL delay on stop (default 5)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="value of a profile parameter, e.g. recording=run.mcap")
    parser.add_argument("--set", action="append", default=[], dest="sets", metavar="SERVICE.FLAG=VALUE",
                        help="set --FLAG VALUE in a service's arguments")
    parser.add_argument("--extra", action="append", default=[], metavar='SERVICE="ARGS"',
                        help="append arguments to a service's command")
    parser.add_argument("--skip", action="append", default=[], metavar="SERVICE",
                        help="do not start this service of the profile")
    dog = WatchdogSettings()
    parser.add_argument("--no-watchdog", dest="watchdog", action="store_false",
                        help="restart services only when they exit, not when they hang")
    parser.add_argument("--health-timeout", type=float, default=dog.health_timeout_s, metavar="SECONDS",
                        help="no Health this long: the service hangs (default %(default)s)")
    parser.add_argument("--stall-after", type=float, default=dog.stall_s, metavar="SECONDS",
                        help="progress stuck this long while inputs arrive: the service hangs "
                             "(default %(default)s)")


def settings_from_args(args: argparse.Namespace) -> LaunchSettings:
    return LaunchSettings(
        profile=args.profile, profiles_file=args.profiles, port=args.port, bind=args.bind,
        router_config=args.router_config, transport=args.transport,
        service_config=args.service_config, robot_id=args.robot_id, connect=args.connect, grace_s=args.grace,
        params=tuple(args.param), sets=tuple(args.sets), extras=tuple(args.extra),
        skip=tuple(args.skip), watchdog=args.watchdog, secure=args.secure,
        watchdog_settings=WatchdogSettings(health_timeout_s=args.health_timeout, stall_s=args.stall_after))


def _run_up(args: argparse.Namespace, output: Output) -> int:
    settings = settings_from_args(args)
    profiles = load_profiles(settings.profiles_file)
    processes = plan(settings, profiles)  # every error of the request surfaces before any start
    stop = threading.Event()
    _install_stop_handlers(stop)
    own_router = get_profile(profiles, settings.profile).router == "own"
    return launch(settings, processes, profiles.restart, stop, output, own_router=own_router)


def _run_show(args: argparse.Namespace, output: Output) -> int:
    settings = settings_from_args(args)
    for process in plan(settings, load_profiles(settings.profiles_file)):
        env = " ".join(f"{key}={value}" for key, value in process.env.items())
        output.line(process.name, f"{env} {shlex.join(process.argv)}".strip())
    return 0


def _run_profiles(args: argparse.Namespace, output: Output) -> int:
    for name, profile in load_profiles(args.profiles).profiles.items():
        output.line(name, f"{profile.description}: {', '.join(profile.services)}")
    return 0


Subcommand = tuple[
    Callable[[argparse.ArgumentParser], None],      # adds its arguments to its sub-parser
    Callable[[argparse.Namespace, Output], int],    # runs it; returns the exit code
    str,                                            # one-line help
]
SUBCOMMANDS: dict[str, Subcommand] = {
    "up": (_add_up_arguments, _run_up, "start the router and a profile's services"),
    "show": (_add_up_arguments, _run_show, "print the commands a profile would run"),
    "profiles": (_add_profiles_file, _run_profiles, "list the profiles"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="humanfollow", description=__doc__.split("\n\n")[0])
    parser.add_argument("--log-level", default="INFO", type=str.upper,
                        choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="launcher log level")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (add_arguments, _run, help_text) in SUBCOMMANDS.items():
        add_arguments(commands.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    output = Output()
    handler = OutputHandler(output)
    handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    LOG.addHandler(handler)
    LOG.setLevel(args.log_level)
    LOG.propagate = False
    _add, run, _help = SUBCOMMANDS[args.command]
    try:
        return run(args, output)
    except ProfileError as error:
        LOG.error("%s", error)
        return 2
    except ValidationError as error:
        LOG.error("invalid arguments: %s", "; ".join(
            f"{'.'.join(str(part) for part in problem['loc'])}: {problem['msg']}"
            for problem in error.errors()))
        return 2
    finally:
        LOG.removeHandler(handler)


if __name__ == "__main__":
    raise SystemExit(main())
