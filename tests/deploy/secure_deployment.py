"""A secure deployment for tests: the bundle of ``deploy.secure init``, its router as a real
process on a loopback TLS port, sessions opened with any role's files (or with broken ones), and
witnesses standing for the base and the tracker that log everything the router delivers."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import zenoh

from deploy.secure.bundle import BundleRequest, make_bundle, router_config_path, service_config_path
from shared.codec import DecodeError, decode, encode
from shared.keys import Keys
from shared.schemas import Ack, Box, CameraIntrinsics, RGBDFrame, TargetInit, VelocityCommand
from tests.procs import ServiceProcess

ROBOT = "robot1"
KEYS = Keys(ROBOT)


def wait_until(condition: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


@dataclass
class SecureDeployment:
    bundle: Path
    port: int
    passwords: dict[str, str]
    router: ServiceProcess | None = None

    @property
    def endpoint(self) -> str:
        return f"tls/localhost:{self.port}"

    def config(self, role: str, *, mode: str = "client", **overrides: object) -> zenoh.Config:
        """The role's own file, pointed at the test router; ``overrides``: path -> value."""
        config = zenoh.Config.from_file(str(service_config_path(self.bundle, role)))
        config.insert_json5("mode", json.dumps(mode))
        config.insert_json5("connect/endpoints", json.dumps([self.endpoint]))
        if mode != "client":
            config.insert_json5("listen/endpoints", "[]")
        for path, value in overrides.items():
            config.insert_json5(path, json.dumps(value))
        return config

    def open(self, role: str, **overrides: object) -> zenoh.Session:
        return zenoh.open(self.config(role, **overrides))


def start_deployment(directory: Path, port: int) -> SecureDeployment:
    bundle = directory / "bundle"
    passwords = make_bundle(BundleRequest(out=bundle, robot_id=ROBOT))
    deployment = SecureDeployment(bundle, port, passwords)
    deployment.router = ServiceProcess("deploy.router", "--config", str(router_config_path(bundle)),
                                       "--listen", f"tls/127.0.0.1:{port}")
    deployment.router.wait_for(r"listening on tls/127\.0\.0\.1:", 20)
    return deployment


# --- messages an attacker sends: well formed, so a real service would act on them -------------
def command(seq: int) -> bytes:
    return encode(VelocityCommand(stamp_ns=time.time_ns(), seq=seq, linear=0.5, angular=0.3,
                                  reason="following"))


def init(seq: int, source: str = "reid") -> bytes:
    return encode(TargetInit(stamp_ns=time.time_ns(), seq=seq, frame_seq=0, source=source,
                             box=Box(x=100, y=80, w=120, h=240)))


def frame(seq: int) -> bytes:
    return encode(RGBDFrame(stamp_ns=time.time_ns(), seq=seq,
                            intrinsics=CameraIntrinsics(fx=500, fy=500, cx=32, cy=24, width=64, height=48),
                            rgb=np.zeros((48, 64, 3), np.uint8)))


@dataclass
class Witness:
    """Sessions that log, per key, the ``seq`` of every message the router delivered to them."""

    seen: dict[str, list[int]] = field(default_factory=dict)
    alive: list[str] = field(default_factory=list)
    sessions: list[zenoh.Session] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def note(self, key: str, payload: bytes) -> None:
        try:
            seq = decode(payload).seq
        except DecodeError:
            seq = -1
        with self.lock:
            self.seen.setdefault(key, []).append(seq)

    def seqs(self, key: str) -> list[int]:
        with self.lock:
            return list(self.seen.get(key, []))

    def subscribe(self, session: zenoh.Session, key_expr: str) -> None:
        session.declare_subscriber(key_expr, lambda sample: self.note(str(sample.key_expr),
                                                                       sample.payload.to_bytes()))

    def serve(self, session: zenoh.Session, key: str) -> None:
        def on_query(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            self.note(key, payload)
            query.reply(key, encode(Ack(stamp_ns=time.time_ns(), seq=0, ok=True)))
        session.declare_queryable(key, on_query)

    def close(self) -> None:
        for session in self.sessions:
            session.close()


def witnesses(deployment: SecureDeployment) -> Witness:
    """The base (sim and ros2 read cmd_vel), the tracker (its inputs and queryable), re-id's
    enrol queryable, the monitor (health, liveliness) and the recorder (every key)."""
    witness = Witness()
    base, bridge, tracker, reid, monitor, recorder = (
        deployment.open(role) for role in ("sim", "ros2", "tracker", "reid", "monitor", "recorder"))
    witness.sessions += [base, bridge, tracker, reid, monitor, recorder]
    witness.subscribe(base, KEYS.cmd_vel.key)
    witness.subscribe(bridge, KEYS.cmd_vel.key)
    witness.subscribe(tracker, KEYS.target_init.key)
    witness.subscribe(tracker, KEYS.reacquired.key)
    witness.serve(tracker, KEYS.tracker_init.key)
    witness.serve(reid, KEYS.enrol.key)
    witness.subscribe(monitor, KEYS.all_health.key)
    witness.subscribe(recorder, KEYS.everything)

    def on_alive(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            with witness.lock:
                witness.alive.append(str(sample.key_expr))
    monitor.liveliness().declare_subscriber(KEYS.all_alive, on_alive, history=True)
    return witness
