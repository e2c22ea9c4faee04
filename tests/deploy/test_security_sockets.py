"""Where the default deployment listens, read from the OS's socket table (/proc/net/tcp, tcp6,
udp, udp6 and each process's fds): only on loopback. Every test talks to 127.0.0.1 only."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from deploy.readiness import wait_until_alive
from deploy.secure.bundle import BundleRequest, make_bundle
from shared.settings import BusSettings
from tests.deploy.socket_table import BoundSocket, descendants, listening_sockets
from tests.deploy.test_deploy_launcher import pid_of
from tests.procs import ServiceProcess
from tests.services.camera.fixtures import make_otb, make_recording

pytestmark = pytest.mark.integration

SIM_PROFILE = ("tracker", "reid", "motion", "pose", "recorder", "monitor")


def sockets_of(pids: dict[str, int]) -> dict[str, list[BoundSocket]]:
    return {name: listening_sockets(pid) for name, pid in pids.items()}


def launched_pids(launcher: ServiceProcess) -> dict[str, int]:
    """The launcher's children by name (from its "started NAME (pid N)" lines)."""
    names = ("router", *SIM_PROFILE, "sim")
    return {name: pid_of(launcher, name) for name in names}


def test_the_default_launch_listens_on_loopback_only_and_services_nowhere(
        tmp_path: Path, free_port: int) -> None:
    """``humanfollow up sim`` as a user runs it (only the port and the files moved): the
    router is the one listener, on 127.0.0.1; the seven services are clients and listen nowhere."""
    with ServiceProcess("deploy.launcher", "up", "sim", "--port", str(free_port),
                        "--param", f"out={tmp_path / 'sim.mcap'}",
                        "--set", f"reid.gallery={tmp_path / 'gallery.npz'}") as launcher:
        launcher.wait_for(r"listening on tcp/127\.0\.0\.1:", 30)
        bus = BusSettings(connect=(f"tcp/127.0.0.1:{free_port}",))
        assert wait_until_alive(bus, SIM_PROFILE, 120, threading.Event()), launcher.output()
        launcher.wait_for(r"started sim \(pid", 60)  # last, once the others are up
        assert wait_until_alive(bus, ["sim"], 60, threading.Event()), launcher.output()
        pids = launched_pids(launcher)
        found = sockets_of(pids)
        every = [pid for pid in descendants(launcher.process.pid)]
        assert set(pids.values()) <= set(every)
        stray = {pid: listening_sockets(pid) for pid in every if pid not in pids.values()}
    assert [str(s) for s in found["router"]] == [f"tcp 127.0.0.1:{free_port}"], found["router"]
    assert {name: sockets for name, sockets in found.items() if name != "router" and sockets} == {}
    # the viewer (the sim profile starts it) serves its page and Foxglove on loopback only
    assert all(s.address.is_loopback for sockets in stray.values() for s in sockets), stray


def test_services_started_by_hand_with_only_connect_listen_nowhere(tmp_path: Path, free_port: int) -> None:
    """The case of issue 14: ``--connect`` and nothing else made a peer listening on every
    interface. Now it is a client: no listening or bound socket at all."""
    endpoint = f"tcp/127.0.0.1:{free_port}"
    dataset = make_otb(tmp_path / "otb", frames=5)
    recording = tmp_path / "rec.mcap"
    make_recording(recording, 300, "humanfollow/robot1/camera/frame")
    commands = {
        "camera": ("services.camera", "--source", f"otb:{dataset}", "--rate", "0.5", "--wait-subscribers", "0"),
        "replay": ("services.replay", str(recording), "--rate", "0.05", "--wait-subscribers", "0"),
        "motion": ("services.motion",),
        "pose": ("services.pose",),
        "monitor": ("services.monitor",),
        "recorder": ("services.recorder", "--out", str(tmp_path / "out.mcap")),
    }
    with ServiceProcess("deploy.router", "--listen", endpoint) as router:
        router.wait_for("listening on", 20)
        processes = {name: ServiceProcess(*argv, "--connect", endpoint) for name, argv in commands.items()}
        try:
            bus = BusSettings(connect=(endpoint,))
            assert wait_until_alive(bus, list(commands), 60, threading.Event()), \
                "\n".join(f"[{name}] {process.output()}" for name, process in processes.items())
            found = sockets_of({name: process.process.pid for name, process in processes.items()})
        finally:
            for process in processes.values():
                process.terminate()
    assert {name: sockets for name, sockets in found.items() if sockets} == {}


def test_a_service_without_bus_flags_is_a_peer_listening_on_loopback_only() -> None:
    """No flag, no file: a peer (it has nowhere to connect), which Zenoh alone would make listen
    on every interface; ours listens on 127.0.0.1 only."""
    with ServiceProcess("services.monitor") as monitor:
        monitor.wait_for(r"monitor: running", 30)
        found = listening_sockets(monitor.process.pid)
    assert found, "the peer opened no listener: the check would see nothing"
    assert all(s.is_loopback and str(s).startswith("tcp 127.0.0.1:") for s in found), found


def test_the_secure_launch_listens_on_tls_loopback_only(tmp_path: Path, free_port: int) -> None:
    """``humanfollow up --secure DIR``: the router on tls/127.0.0.1 only, the services nowhere,
    and each service runs with its own role (monitor sees the others through the ACL)."""
    bundle = tmp_path / "bundle"
    make_bundle(BundleRequest(out=bundle))
    profiles = tmp_path / "profiles.yaml"
    profiles.write_text("profiles:\n  test:\n    description: secure launch\n    services:\n"
                        "      motion: {}\n      monitor: {args: [--period-s, '0.5']}\n")
    with ServiceProcess("deploy.launcher", "up", "test", "--profiles", str(profiles),
                        "--port", str(free_port), "--secure", str(bundle)) as launcher:
        launcher.wait_for(r"listening on tls/127\.0\.0\.1:", 20)
        launcher.wait_for(r"^\[monitor\] .*status motion: alive, running", 90)
        pids = {name: pid_of(launcher, name) for name in ("router", "motion", "monitor")}
        found = sockets_of(pids)
        assert launcher.terminate(timeout=15) < 5.0
        assert launcher.process.returncode == 0
    assert [str(s) for s in found["router"]] == [f"tcp 127.0.0.1:{free_port}"]
    assert found["motion"] == [] and found["monitor"] == []
