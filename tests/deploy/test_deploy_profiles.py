"""deploy.profiles: the profile file is validated, overrides and parameters resolve as documented."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from deploy.profiles import (
    DEFAULT_PROFILES,
    ProfileError,
    customise,
    get_profile,
    load_profiles,
    resolve,
)

BUS = {"HF_ZENOH_MODE": "client", "HF_ZENOH_CONNECT": "tcp/127.0.0.1:7447"}


def test_shipped_profiles_have_the_documented_services() -> None:
    profiles = load_profiles(DEFAULT_PROFILES)
    assert list(profiles.profiles) == ["sim", "replay", "robot", "ros2"]
    sim = get_profile(profiles, "sim")
    assert set(sim.services) >= {"sim", "tracker", "reid", "motion", "pose", "recorder"}
    assert sim.services["sim"].args == ("--scenario", "short_disappearance", "--realtime")
    replay = get_profile(profiles, "replay")
    assert set(replay.services) >= {"replay", "tracker", "reid", "pose", "recorder"}
    assert replay.services["replay"].args == ("${recording}", "--lockstep")
    robot = get_profile(profiles, "robot")
    assert set(robot.services) >= {"camera", "tracker", "reid", "motion", "pose"}
    assert robot.services["camera"].args == ("--source", "realsense")
    ros2 = get_profile(profiles, "ros2")
    assert set(ros2.services) == {"ros2", "tracker", "reid", "motion", "pose", "monitor"}
    assert ros2.router == "external" and sim.router == replay.router == robot.router == "own"
    for profile, source in ((sim, "sim"), (replay, "replay"), (robot, "camera"), (ros2, "ros2")):
        # the frame source starts last, once everything that consumes its frames is up
        assert list(profile.services)[-1] == source
    assert sim.services["sim"].ends_launch and replay.services["replay"].ends_launch


def runnable_with_dash_m(module: str) -> bool:
    """``python -m module`` works: a module, or a package with ``__main__``."""
    spec = importlib.util.find_spec(module)
    if spec is None:
        return False
    if spec.submodule_search_locations is not None:  # a package
        return importlib.util.find_spec(f"{module}.__main__") is not None
    return True


def test_every_profile_service_is_runnable() -> None:
    """Fails until every service of every profile exists (services are written by other helpers)."""
    missing = sorted({f"{spec.module or 'services.' + service} (profile {name})"
                      for name, profile in load_profiles(DEFAULT_PROFILES).profiles.items()
                      for service, spec in profile.services.items()
                      if not runnable_with_dash_m(spec.module or f"services.{service}")})
    assert not missing, f"not runnable with python -m: {', '.join(missing)}"


BAD_PROFILES = [
    ("not: [valid", "is not valid YAML"),
    ("profiles: {}", "profiles: List should have at least 1 item|profiles: Dictionary should have at least 1"),
    ("profiles: {sim: {description: x, services: {}}}", "profiles.sim.services"),
    ("profiles: {sim: {description: x, services: {Tracker: {}}}}", "must match"),
    ("profiles: {sim: {description: x, services: {tracker: {argz: []}}}}", "argz: Extra inputs are not permitted"),
    ("profiles: {sim: {description: x, services: {tracker: {args: '--a'}}}}", "profiles.sim.services.tracker.args"),
    ("profiles: {sim: {description: x, services: {tracker: {restart: sometimes}}}}", "restart"),
    ("profiles: {sim: {description: x, services: {tracker: {module: 'os; rm'}}}}", "dotted Python module"),
    ("profiles: {sim: {description: x, services: {replay: {args: ['${rec}']}}}}", "uses ${rec}"),
    ("restart: {max_failures: 0}\nprofiles: {sim: {description: x, services: {a: {}}}}", "restart.max_failures"),
    ("profiles: {sim: {services: {a: {}}}}", "profiles.sim.description: Field required"),
]


@pytest.mark.parametrize("text,message", BAD_PROFILES, ids=[text[:40] for text, _ in BAD_PROFILES])
def test_bad_profile_files_give_a_clear_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "profiles.yaml"
    path.write_text(text)
    with pytest.raises(ProfileError) as error:
        load_profiles(path)
    assert str(path) in str(error.value)
    assert any(part in str(error.value) for part in message.split("|")), str(error.value)


def test_missing_file_and_unknown_profile(tmp_path: Path) -> None:
    with pytest.raises(ProfileError, match="cannot read profile file"):
        load_profiles(tmp_path / "nope.yaml")
    with pytest.raises(ProfileError, match="no profile 'simulation'; known: sim, replay, robot"):
        get_profile(load_profiles(), "simulation")


def test_resolve_builds_python_m_commands_with_the_bus_environment() -> None:
    profile = get_profile(load_profiles(), "replay")
    processes = resolve(profile, python="/py", params=["recording=/data/walk.mcap"], bus_env=BUS)
    replay = processes[-1]
    assert replay.argv == ("/py", "-m", "services.replay", "/data/walk.mcap", "--lockstep")
    assert replay.env == BUS
    assert replay.ends_launch
    recorder = next(process for process in processes if process.name == "recorder")
    assert recorder.argv[-2:] == ("--out", "recordings/replay.mcap")  # the param's default
    with pytest.raises(ProfileError, match="missing --param recording"):
        resolve(profile, python="/py", bus_env=BUS)
    with pytest.raises(ProfileError, match="unknown --param speed"):
        resolve(profile, python="/py", params=["recording=a", "speed=2"], bus_env=BUS)
    with pytest.raises(ProfileError, match="NAME=VALUE"):
        resolve(profile, python="/py", params=["recording"], bus_env=BUS)


def test_customise_sets_flags_appends_extras_and_skips() -> None:
    sim = get_profile(load_profiles(), "sim")
    changed = customise(sim, sets=["sim.scenario=long_occlusion", "tracker.log-level=DEBUG"],
                        extras=['sim=--seed 3 --name "a b"'], skip=["recorder"])
    assert changed.services["sim"].args == (
        "--scenario", "long_occlusion", "--realtime", "--seed", "3", "--name", "a b")
    assert changed.services["tracker"].args == ("--log-level", "DEBUG")
    assert "recorder" not in changed.services
    assert "recorder" in sim.services  # the original is unchanged (frozen models, copies)
    flag_only = customise(sim, sets=["sim.realtime=yes"])
    assert flag_only.services["sim"].args == ("--scenario", "short_disappearance", "--realtime", "yes")
    for kwargs, message in (({"skip": ["camera"]}, "no service 'camera'"),
                            ({"sets": ["sim=3"]}, "SERVICE.FLAG=VALUE"),
                            ({"skip": list(sim.services)}, "every service")):
        with pytest.raises(ProfileError, match=message):
            customise(sim, **kwargs)


def test_service_without_bus_gets_only_its_own_environment(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("profiles: {t: {description: x, services: {"
                    "tool: {module: deploy.router, bus: false, env: {A: '1'}}, monitor: {}}}}")
    tool, monitor = resolve(get_profile(load_profiles(path), "t"), python="py", bus_env=BUS)
    assert tool.env == {"A": "1"} and tool.argv == ("py", "-m", "deploy.router")
    assert monitor.env == BUS and monitor.argv == ("py", "-m", "services.monitor")


def test_a_profile_with_an_external_router_starts_no_router(tmp_path) -> None:  # noqa: ANN001
    from deploy.launcher import LaunchSettings, bus_environment, plan
    profiles = load_profiles(DEFAULT_PROFILES)
    settings = LaunchSettings(profile="ros2", connect="tcp/127.0.0.1:7500")
    processes = plan(settings, profiles)
    assert [p.name for p in processes] == list(get_profile(profiles, "ros2").services)
    assert all(p.env["HF_ZENOH_CONNECT"] == "tcp/127.0.0.1:7500" for p in processes)
    assert bus_environment(LaunchSettings(profile="ros2"))["HF_ZENOH_CONNECT"] == "tcp/127.0.0.1:7447"
    assert plan(LaunchSettings(profile="sim"), profiles)[0].name == "router"
