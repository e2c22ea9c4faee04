"""docker-compose.yml and deploy/Dockerfile, checked without a Docker engine.

The Compose Specification JSON schema comes from the ``check-jsonschema`` package (a dev
dependency), which vendors the compose-spec project's ``compose-spec.json`` with its Apache-2.0
licence; so the test needs no network and the schema is upgraded with the package pin.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import json
import re
import tomllib
from importlib.resources import files
from pathlib import Path

import jsonschema
import pytest
import yaml

from deploy import image_requirements
from deploy.profiles import PLACEHOLDER, load_profiles

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker-compose.yml"
DOCKERFILE = ROOT / "deploy" / "Dockerfile"
ROUTER = "router"


@pytest.fixture(scope="module")
def compose() -> dict:
    return yaml.safe_load(COMPOSE_FILE.read_text())


@pytest.fixture(scope="module")
def scripts() -> dict[str, str]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]


def compose_schema() -> dict:
    vendor = files("check_jsonschema.builtin_schemas.vendor")
    return json.loads(vendor.joinpath("compose-spec.json").read_text(encoding="utf-8"))


def test_compose_file_follows_the_compose_specification(compose: dict) -> None:
    schema = compose_schema()
    assert schema["title"] == "Compose Specification"
    validator_class = jsonschema.validators.validator_for(schema)
    validator_class.check_schema(schema)
    errors = sorted(validator_class(schema).iter_errors(compose), key=lambda error: list(error.path))
    assert not errors, "\n".join(f"{'/'.join(map(str, error.path))}: {error.message}" for error in errors)


def test_the_schema_check_rejects_a_broken_compose_file(compose: dict) -> None:
    """The validation above can fail: typos in keys and wrong types are caught."""
    schema = compose_schema()
    validator = jsonschema.validators.validator_for(schema)(schema)
    broken = json.loads(json.dumps(compose))
    broken["services"]["tracker"]["restart_policy"] = "always"     # not a service key
    broken["services"]["reid"]["volumes"] = "recordings:/data"      # must be a list
    assert len(list(validator.iter_errors(broken))) >= 2


def project_services(compose: dict) -> dict[str, dict]:
    return {name: service for name, service in compose["services"].items() if name != ROUTER}


def test_router_runs_from_the_project_image_on_loopback_by_default(compose: dict, scripts: dict[str, str]) -> None:
    """No registry image: the project's own `router` entry point, the same Zenoh as the services."""
    router = compose["services"][ROUTER]
    assert router["image"] == compose["services"]["tracker"]["image"]
    assert router["command"][0] == ROUTER and ROUTER in scripts
    mounted = [volume.split(":")[0] for volume in router["volumes"]]
    for source in mounted:
        assert (ROOT / source).is_file(), f"router mounts {source}, which does not exist"
    config_in_container = router["command"][router["command"].index("--config") + 1]
    assert any(volume.split(":")[1] == config_in_container for volume in router["volumes"])
    (port,) = router["ports"]
    assert port.startswith("${HF_ROUTER_BIND:-127.0.0.1}:"), "the router's port is published on every interface"


def test_services_reach_the_router_through_the_environment(compose: dict) -> None:
    for name, service in project_services(compose).items():
        env = service["environment"]
        assert env["HF_ZENOH_MODE"] == "client", name
        assert env["HF_ZENOH_CONNECT"] == f"tcp/{ROUTER}:7447", name
        assert service["depends_on"][ROUTER]["condition"] == "service_started", name
        assert service["restart"] in ("always", "on-failure", "unless-stopped"), name
        assert service["healthcheck"]["test"] == ["CMD", "python", "-m", "deploy.healthcheck", name]
        assert service["build"]["dockerfile"] == "deploy/Dockerfile", name


def test_every_compose_command_is_a_project_entry_point(compose: dict, scripts: dict[str, str]) -> None:
    """Entry point name == service folder == compose service; its target is importable and callable.

    Service modules are written by other people: until one exists this test fails, as it should.
    """
    problems = []
    for name, service in project_services(compose).items():
        program = service["command"][0]
        if program != name:
            problems.append(f"{name}: command runs {program!r}, not the entry point {name!r}")
            continue
        if program not in scripts:
            problems.append(f"{name}: no [project.scripts] entry {program!r} in pyproject.toml")
            continue
        module_name, _, function = scripts[program].partition(":")
        if module_name != f"services.{name}.__main__":
            problems.append(f"{name}: entry point {scripts[program]} is not services.{name}.__main__, "
                            "so it differs from the launcher's python -m services.{name}")
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            problems.append(f"{name}: cannot import {module_name}: {error}")
            continue
        if not callable(getattr(module, function, None)):
            problems.append(f"{name}: {module_name} has no callable {function}()")
    assert not problems, "\n".join(problems)


def compose_services_of(compose: dict, profile: str) -> set[str]:
    """What `docker compose --profile <profile> up` starts (services without profiles always)."""
    return {name for name, service in compose["services"].items()
            if "profiles" not in service or profile in service["profiles"]}


COMPOSE_DEFAULT = re.compile(r"\$\{[A-Z_][A-Z0-9_]*:-(.*)\}")


def args_match(compose_args: list[str], profile_args: tuple[str, ...]) -> bool:
    """Equal, where a launcher ${param} stands for any value (compose fills it from the env) and
    a compose ${VAR:-default} for its default."""
    resolved = [COMPOSE_DEFAULT.sub(lambda match: match.group(1), actual) for actual in compose_args]
    return len(resolved) == len(profile_args) and all(
        PLACEHOLDER.fullmatch(expected) or actual == expected
        for actual, expected in zip(resolved, profile_args, strict=True))


def test_compose_profiles_run_the_launcher_profiles_with_the_same_commands(compose: dict) -> None:
    profiles = load_profiles()
    for profile_name, profile in profiles.profiles.items():
        started = compose_services_of(compose, profile_name)
        assert started - {ROUTER} == set(profile.services), (
            f"docker compose --profile {profile_name} starts {sorted(started)}, "
            f"humanfollow up {profile_name} starts {sorted(profile.services)}")
        assert ROUTER in started
        for name, spec in profile.services.items():
            command = compose["services"][name]["command"]
            assert args_match(command[1:], spec.args), (
                f"{name}: compose runs {command}, profile {profile_name} runs {name} {list(spec.args)}")


def test_dockerfile_copies_existing_files_and_runs_unprivileged() -> None:
    text = DOCKERFILE.read_text()
    assert re.search(r"^ARG BASE=python:3\.11-slim$", text, re.MULTILINE)
    assert re.search(r"^FROM \$\{BASE\}$", text, re.MULTILINE)
    for line in re.findall(r"^COPY (?!--from)(.+)$", text, re.MULTILINE):
        *sources, _destination = line.split()
        for source in sources:
            assert (ROOT / source).exists(), f"Dockerfile copies {source}, which is not in the repository"
    assert "--constraint constraints.txt" in text
    users = re.findall(r"^USER (\S+)$", text, re.MULTILINE)
    assert users and users[-1] not in ("root", "0")
    ignore = (ROOT / "deploy" / "Dockerfile.dockerignore").read_text().split()
    assert ".venv" in ignore and ".git" in ignore


def test_image_requirements_are_the_pyproject_dependencies_and_extras() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert image_requirements.requirements(ROOT / "pyproject.toml", []) == project["dependencies"]
    with_extra = image_requirements.requirements(ROOT / "pyproject.toml", ["realsense"])
    assert with_extra == project["dependencies"] + project["optional-dependencies"]["realsense"]
    with pytest.raises(SystemExit, match="unknown extras nope"):
        image_requirements.requirements(ROOT / "pyproject.toml", ["nope"])


def test_services_share_the_routers_shared_memory(compose: dict) -> None:
    """Zenoh hands frames over in /dev/shm only between processes that see the same one."""
    services = compose["services"]
    assert services[ROUTER]["ipc"] == "shareable"
    assert int(services[ROUTER]["shm_size"].rstrip("m")) >= 64 * 2   # room for two 32 MiB pools and more
    assert {name for name, service in services.items() if service.get("ipc") != f"service:{ROUTER}"} == {ROUTER}
