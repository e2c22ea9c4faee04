"""The launcher as a real process: router + real services, a SIGKILL and a restart, a clean stop."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deploy.launcher import main as launcher_main
from deploy.secure.bundle import BundleRequest, make_bundle, router_config_path, service_config_path
from tests.procs import ROOT, ServiceProcess

pytestmark = pytest.mark.integration

FAST_RESTARTS = "restart: {initial_backoff_s: 0.2, max_backoff_s: 1.0, stable_after_s: 30, max_failures: 3}\n"


def write_profiles(tmp_path: Path, services: str) -> Path:
    path = tmp_path / "profiles.yaml"
    path.write_text(FAST_RESTARTS + "profiles:\n  test:\n    description: launcher test\n"
                    f"    services:\n{services}")
    return path


def pid_of(launcher: ServiceProcess, name: str, after: float = 0.0) -> int:
    stamp = launcher.wait_for(rf"started {name} \(pid \d+\)", 20, after=after)
    for line_stamp, line in launcher.lines:
        if line_stamp == stamp and (match := re.search(rf"started {name} \(pid (\d+)\)", line)):
            return int(match.group(1))
    raise AssertionError(f"no pid for {name}")


def gone(pid: int) -> bool:
    """The process has exited (and been reaped by its parent, the launcher)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_launcher_restarts_a_killed_service_and_stops_everything(tmp_path: Path, free_port: int) -> None:
    profiles = write_profiles(tmp_path, "      monitor: {args: [--period-s, '0.5']}\n")
    with ServiceProcess("deploy.launcher", "up", "test", "--profiles", str(profiles),
                        "--port", str(free_port), "--grace", "3") as launcher:
        router_pid = pid_of(launcher, "router")
        first = pid_of(launcher, "monitor")
        # a real service found the router through the injected HF_ZENOH_* environment
        launcher.wait_for(r"^\[monitor\] .*peer monitor alive", 30)
        bus_flags = ["--mode", "client", "--connect", f"tcp/127.0.0.1:{free_port}"]
        health = subprocess.run([sys.executable, "-m", "deploy.healthcheck", "monitor", *bus_flags],
                                cwd=ROOT, capture_output=True, text=True, timeout=30)
        assert health.returncode == 0, health.stderr
        absent = subprocess.run(
            [sys.executable, "-m", "deploy.healthcheck", "tracker", "--timeout", "0.5", *bus_flags],
            cwd=ROOT, capture_output=True, text=True, timeout=30)
        assert absent.returncode == 1 and "tracker is not healthy" in absent.stderr
        assert "no liveliness token" in absent.stderr

        killed = time.monotonic()
        os.kill(first, 9)
        launcher.wait_for(r"monitor was killed by SIGKILL after [\d.]+ s; restarting in 0\.2 s "
                          r"\(failure 1 of 3\)", 10, after=killed)
        second = pid_of(launcher, "monitor", after=killed)
        assert second != first
        launcher.wait_for(r"^\[monitor\] .*peer monitor alive", 30, after=killed)

        took = launcher.terminate(timeout=15)
        assert took < 5.0, f"launcher took {took:.1f} s to stop:\n{launcher.output()}"
        assert launcher.process.returncode == 0
        launcher.wait_for(r"all processes stopped", 1)
        assert gone(second) and gone(router_pid), launcher.output()
        # services stop before the router they talk through
        output = launcher.output()
        assert output.index("monitor: stopped") < output.index("router session closed")


def test_a_killed_router_is_restarted_and_services_reconnect(tmp_path: Path, free_port: int) -> None:
    profiles = write_profiles(tmp_path, "      monitor: {args: [--period-s, '0.5']}\n"
                                        "      other: {module: services.monitor, args: [--name, other]}\n")
    with ServiceProcess("deploy.launcher", "up", "test", "--profiles", str(profiles),
                        "--port", str(free_port), "--grace", "3") as launcher:
        router = pid_of(launcher, "router")
        launcher.wait_for(r"^\[monitor\] .*peer other alive", 30)
        killed = time.monotonic()
        os.kill(router, 9)
        launcher.wait_for(r"^\[monitor\] .*peer other gone", 10, after=killed)
        assert pid_of(launcher, "router", after=killed) != router
        # the clients find the new router on the same port by themselves
        launcher.wait_for(r"^\[monitor\] .*peer other alive", 20, after=killed)
        assert launcher.terminate(timeout=15) < 5.0
        assert launcher.process.returncode == 0


def test_launcher_runs_services_over_tls_with_passwords_by_configuration_only(
        tmp_path: Path, free_port: int) -> None:
    """The generic flags with files of a secure bundle (``--secure DIR`` does this per service)."""
    bundle = tmp_path / "bundle"
    make_bundle(BundleRequest(out=bundle))
    profiles = write_profiles(tmp_path, "      monitor: {args: [--period-s, '0.5']}\n")
    with ServiceProcess("deploy.launcher", "up", "test", "--profiles", str(profiles),
                        "--port", str(free_port), "--transport", "tls",
                        "--router-config", str(router_config_path(bundle)),
                        "--service-config", str(service_config_path(bundle, "monitor"))) as launcher:
        launcher.wait_for(r"listening on tls/127\.0\.0\.1:", 20)
        launcher.wait_for(r"^\[monitor\] .*status monitor: alive, running", 30)
        assert launcher.terminate(timeout=15) < 5.0
        assert launcher.process.returncode == 0


def test_launcher_gives_up_on_a_service_that_keeps_failing(tmp_path: Path, free_port: int) -> None:
    # a real project module that fails at once: the router with a config file that is not there
    profiles = write_profiles(
        tmp_path, "      broken: {module: deploy.router, bus: false, args: [--config, /nonexistent.json5]}\n")
    result = subprocess.run(
        [sys.executable, "-m", "deploy.launcher", "up", "test", "--profiles", str(profiles),
         "--port", str(free_port)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stdout
    assert "[broken]" in result.stdout and "does not exist" in result.stdout  # its log, prefixed
    assert re.search(r"broken exited with code 2 after [\d.]+ s; restarting in 0\.2 s \(failure 1 of 3\)",
                     result.stdout)
    assert re.search(r"restarting in 0\.4 s \(failure 2 of 3\)", result.stdout)  # back-off doubles
    assert "3 failures in a row, giving up" in result.stdout
    assert "all processes stopped" in result.stdout


@pytest.mark.parametrize("policy,service,expected", [
    ("never", "{module: deploy.router, bus: false, args: [--config, /nonexistent.json5], restart: never}",
     [r"broken exited with code 2 after [\d.]+ s; restart policy is never"]),
    ("always", "{module: deploy.launcher, bus: false, args: [profiles], restart: always}",
     [r"broken exited with code 0 after [\d.]+ s; restarting in 0\.2 s \(failure 1 of 3\)",
      r"3 failures in a row, giving up"]),
])
def test_restart_policies_never_and_always(tmp_path: Path, free_port: int, policy: str, service: str,
                                           expected: list[str]) -> None:
    profiles = write_profiles(tmp_path, f"      broken: {service}\n")
    result = subprocess.run(
        [sys.executable, "-m", "deploy.launcher", "up", "test", "--profiles", str(profiles),
         "--port", str(free_port)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stdout
    for pattern in expected:
        assert re.search(pattern, result.stdout), (policy, result.stdout)
    assert result.stdout.count("started broken") == (1 if policy == "never" else 3)


def test_launcher_refuses_a_port_that_is_already_taken(tmp_path: Path, free_port: int) -> None:
    """Otherwise its readiness probe would find the other router and the services would join it."""
    profiles = write_profiles(tmp_path, "      monitor: {}\n")
    with socket.socket() as other:
        other.bind(("127.0.0.1", free_port))
        other.listen()
        result = subprocess.run(
            [sys.executable, "-m", "deploy.launcher", "up", "test", "--profiles", str(profiles),
             "--port", str(free_port)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1, result.stdout
    assert f"port {free_port} is already in use" in result.stdout
    assert "started" not in result.stdout


def test_a_clean_exit_of_an_ends_launch_service_ends_the_launch(tmp_path: Path, free_port: int) -> None:
    profiles = write_profiles(
        tmp_path, "      lister: {module: deploy.launcher, bus: false, args: [profiles], ends_launch: true}\n")
    result = subprocess.run(
        [sys.executable, "-m", "deploy.launcher", "up", "test", "--profiles", str(profiles),
         "--port", str(free_port)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout
    assert re.search(r"^\[lister\]\s+\[sim\]", result.stdout, re.MULTILINE)  # the child's output
    assert "lister finished (code 0" in result.stdout and "ending the launch" in result.stdout


def test_bad_profile_or_arguments_exit_2_before_starting_anything(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("profiles: {test: {description: x, services: {tracker: {restart: sometimes}}}}")
    for args, message in ((["up", "test", "--profiles", str(bad)], "invalid profile file"),
                          (["up", "nope"], "no profile 'nope'"),
                          (["up", "replay"], "missing --param recording"),
                          (["up", "sim", "--skip", "camera"], "no service 'camera'"),
                          (["up", "sim", "--port", "70000"], "port")):
        code = launcher_main(args)
        output = capsys.readouterr().out
        assert code == 2, (args, output)
        assert message in output, (args, output)
        assert "started router" not in output


def test_show_prints_the_same_commands_compose_runs() -> None:
    result = subprocess.run([sys.executable, "-m", "deploy.launcher", "show", "sim", "--port", "7500"],
                            cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stdout
    assert re.search(r"^\[sim\]\s+HF_ZENOH_MODE=client HF_ZENOH_CONNECT=tcp/127\.0\.0\.1:7500 HF_ROBOT_ID=robot1 "
                     r"\S+ -m services\.sim --scenario short_disappearance --realtime$", result.stdout, re.MULTILINE)
    assert re.search(r"^\[router\]\s+\S+ -m deploy\.router --config \S+router\.json5 --listen tcp/127\.0\.0\.1:7500$",
                     result.stdout, re.MULTILINE)


def test_children_do_not_outlive_a_killed_launcher(tmp_path: Path, free_port: int) -> None:
    profiles = write_profiles(tmp_path, "      monitor: {}\n")
    with ServiceProcess("deploy.launcher", "up", "test", "--profiles", str(profiles),
                        "--port", str(free_port)) as launcher:
        pids = [pid_of(launcher, "router"), pid_of(launcher, "monitor")]
        launcher.wait_for(r"^\[monitor\] .*monitor: running", 30)
        launcher.kill()
        deadline = time.monotonic() + 5.0
        while not all(_exited(pid) for pid in pids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert all(_exited(pid) for pid in pids), "orphans left running after the launcher died"


def _exited(pid: int) -> bool:
    """Gone or a zombie (an orphan is reaped by init, not by the killed launcher)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_the_source_starts_only_when_the_other_services_are_alive(tmp_path: Path,
                                                                  free_port: int) -> None:
    profiles = write_profiles(
        tmp_path, "      monitor: {}\n"
        "      lister: {module: deploy.launcher, bus: false, args: [profiles], ends_launch: true}\n")
    result = subprocess.run(
        [sys.executable, "-m", "deploy.launcher", "up", "test", "--profiles", str(profiles),
         "--port", str(free_port)], cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert result.returncode == 0, result.stdout
    output = result.stdout
    # the launcher saw the monitor's liveliness token before it started the source
    assert output.index("monitor are up: starting lister") < output.index("started lister")
