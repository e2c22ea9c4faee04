"""Launch profiles: which services a deployment runs, with which flags (``deploy/profiles.yaml``).

A profile names services; each becomes ``python -m services.<name> <args>`` (or another module).
The launcher adds the bus endpoints through the ``HF_ZENOH_*`` environment, exactly as
``docker-compose.yml`` does, so a service command is the same in both. Arguments may use
``${param}`` placeholders that the profile declares (e.g. the recording of the replay profile),
filled from ``humanfollow up replay --param recording=run.mcap``.

The file is validated when loaded; anything wrong raises ``ProfileError`` naming the file and
the offending entry.
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

DEFAULT_PROFILES = Path(__file__).with_name("profiles.yaml")
"""The profiles shipped with the project: sim, replay, robot."""

NAME_PATTERN = r"^[a-z][a-z0-9_]*$"
PLACEHOLDER = re.compile(r"\$\{([a-z][a-z0-9_]*)\}")
MODULE_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class ProfileError(ValueError):
    """A profile file that cannot be used, or a launch request that does not fit the profile."""


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class RestartPolicy(Frozen):
    """How the launcher restarts a crashed service."""

    initial_backoff_s: float = Field(0.5, gt=0, description="wait before the first restart")
    max_backoff_s: float = Field(10.0, gt=0, description="the wait doubles per failure up to this")
    stable_after_s: float = Field(
        10.0, gt=0, description="a run this long resets the back-off and the failure count")
    max_failures: int = Field(
        5, ge=1, description="consecutive failures (without a stable run) before the launch gives up")


class ParamSpec(Frozen):
    """A value the user supplies at launch time and ``${name}`` inserts into arguments."""

    help: str = Field(description="what the value is, shown when it is missing")
    default: str | None = Field(None, description="used when not given; None makes it required")


class ServiceSpec(Frozen):
    """One process of a profile."""

    module: str | None = Field(
        None, description="Python module run with -m; default services.<service name>")
    args: tuple[str, ...] = Field((), description="command-line arguments; ${param} placeholders allowed")
    env: dict[str, str] = Field(default_factory=dict, description="extra environment variables")
    restart: Literal["on-failure", "always", "never"] = Field(
        "on-failure", description="on-failure: restart unless it exited with code 0")
    ends_launch: bool = Field(
        False, description="when it exits by itself with code 0 (e.g. the end of a replay), "
                           "stop every service and end the launch successfully")
    bus: bool = Field(True, description="give it the launcher's Zenoh endpoints (HF_ZENOH_* env)")

    @field_validator("module")
    @classmethod
    def _module_name(cls, module: str | None) -> str | None:
        if module is not None and not MODULE_PATTERN.match(module):
            raise ValueError(f"{module!r} is not a dotted Python module name")
        return module


class Profile(Frozen):
    """A named set of services started together."""

    description: str = Field(description="one line: what this profile runs")
    router: Literal["own", "external"] = Field(
        "own", description="own: the launcher starts deploy.router first; external: the services join a "
                           "router that already runs (a ROS 2 robot's rmw_zenohd) at the launcher's --connect")
    params: dict[str, ParamSpec] = Field(default_factory=dict, description="launch-time values")
    services: dict[str, ServiceSpec] = Field(min_length=1, description="in start order")

    @field_validator("services", "params")
    @classmethod
    def _names(cls, entries: dict[str, object]) -> dict[str, object]:
        for name in entries:
            if not re.match(NAME_PATTERN, name):
                raise ValueError(f"name {name!r} must match {NAME_PATTERN}")
        return entries

    @model_validator(mode="after")
    def _placeholders_declared(self) -> Profile:
        for name, service in self.services.items():
            for arg in service.args:
                for param in PLACEHOLDER.findall(arg):
                    if param not in self.params:
                        raise ValueError(f"service {name!r} uses ${{{param}}}, which params does not declare")
        return self


class ProfileFile(Frozen):
    """The whole ``profiles.yaml``."""

    restart: RestartPolicy = Field(default_factory=RestartPolicy, description="for every service")
    profiles: dict[str, Profile] = Field(min_length=1, description="profile name -> profile")


class ProcessSpec(Frozen):
    """A fully resolved process: what the supervisor runs."""

    name: str = Field(description="prefix of its log lines and its name in messages")
    argv: tuple[str, ...] = Field(min_length=1, description="program and arguments")
    env: dict[str, str] = Field(default_factory=dict, description="added to the launcher's environment")
    restart: Literal["on-failure", "always", "never"] = Field("on-failure", description="see ServiceSpec")
    ends_launch: bool = Field(False, description="see ServiceSpec")


def load_profiles(path: Path = DEFAULT_PROFILES) -> ProfileFile:
    """Read and validate a profile file."""
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ProfileError(f"cannot read profile file {path}: {error}") from error
    except yaml.YAMLError as error:
        raise ProfileError(f"{path} is not valid YAML: {error}") from error
    try:
        return ProfileFile.model_validate(raw)
    except ValidationError as error:
        problems = "; ".join(
            f"{'.'.join(str(part) for part in problem['loc']) or '<top level>'}: {problem['msg']}"
            for problem in error.errors())
        raise ProfileError(f"invalid profile file {path}: {problems}") from error


def get_profile(profiles: ProfileFile, name: str) -> Profile:
    if name not in profiles.profiles:
        raise ProfileError(f"no profile {name!r}; known: {', '.join(profiles.profiles)}")
    return profiles.profiles[name]


def _parse_pairs(pairs: Iterable[str], what: str) -> list[tuple[str, str]]:
    parsed = []
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ProfileError(f"{what} {pair!r} must look like NAME=VALUE")
        parsed.append((key, value))
    return parsed


def _set_flag(args: tuple[str, ...], flag: str, value: str) -> tuple[str, ...]:
    """Replace the value of ``--flag`` (or ``--flag=...``) in ``args``, or append it."""
    option = f"--{flag}"
    out = list(args)
    for index, arg in enumerate(out):
        if arg.startswith(option + "="):
            out[index] = f"{option}={value}"
            return tuple(out)
        if arg == option:
            if index + 1 < len(out) and not out[index + 1].startswith("--"):
                out[index + 1] = value
            else:
                out.insert(index + 1, value)
            return tuple(out)
    return (*out, option, value)


def customise(profile: Profile, *, sets: Iterable[str] = (), extras: Iterable[str] = (),
              skip: Iterable[str] = ()) -> Profile:
    """Apply launch-time changes: ``--set svc.flag=value``, ``--extra svc="--a 1"``, ``--skip svc``."""
    services = dict(profile.services)

    def known(name: str, what: str) -> ServiceSpec:
        if name not in services:
            raise ProfileError(f"{what}: profile has no service {name!r}; it has {', '.join(services)}")
        return services[name]

    for name in skip:
        known(name, "--skip")
        del services[name]
    for target, value in _parse_pairs(sets, "--set"):
        name, dot, flag = target.partition(".")
        if not dot or not flag:
            raise ProfileError(f"--set {target!r} must look like SERVICE.FLAG=VALUE")
        spec = known(name, "--set")
        services[name] = spec.model_copy(update={"args": _set_flag(spec.args, flag, value)})
    for name, value in _parse_pairs(extras, "--extra"):
        spec = known(name, "--extra")
        services[name] = spec.model_copy(update={"args": (*spec.args, *shlex.split(value))})
    if not services:
        raise ProfileError("every service of the profile was skipped")
    return profile.model_copy(update={"services": services})


def resolve(profile: Profile, *, python: str, params: Iterable[str] = (),
            bus_env: Mapping[str, str]) -> list[ProcessSpec]:
    """The processes of a profile, placeholders filled, in start order."""
    given = dict(_parse_pairs(params, "--param"))
    unknown = set(given) - set(profile.params)
    if unknown:
        raise ProfileError(f"unknown --param {', '.join(sorted(unknown))}; "
                           f"the profile takes: {', '.join(profile.params) or 'none'}")
    values: dict[str, str] = {}
    for name, spec in profile.params.items():
        if name in given:
            values[name] = given[name]
        elif spec.default is not None:
            values[name] = spec.default
        else:
            raise ProfileError(f"missing --param {name}=... ({spec.help})")

    def fill(arg: str) -> str:
        return PLACEHOLDER.sub(lambda match: values[match.group(1)], arg)

    processes = []
    for name, service in profile.services.items():
        module = service.module or f"services.{name}"
        env = {**(dict(bus_env) if service.bus else {}), **service.env}
        processes.append(ProcessSpec(
            name=name, argv=(python, "-m", module, *(fill(arg) for arg in service.args)),
            env=env, restart=service.restart, ends_launch=service.ends_launch))
    return processes
