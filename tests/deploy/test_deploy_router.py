"""deploy.router: a real router process, clients through it, its example configurations."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from tests.procs import ROOT, ServiceProcess

pytestmark = pytest.mark.integration

ZENOH_DIR = ROOT / "deploy" / "zenoh"


def client_config(endpoint: str, base: Path | None = None, **overrides: str) -> zenoh.Config:
    config = zenoh.Config.from_file(str(base)) if base else zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    for key, value in overrides.items():
        config.insert_json5(key.replace(".", "/"), json.dumps(value))
    return config


def wait_until(condition, timeout: float) -> bool:  # noqa: ANN001 - a zero-argument predicate
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


@pytest.fixture
def router(free_port: int) -> Iterator[tuple[ServiceProcess, str]]:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    with ServiceProcess("deploy.router", "--listen", endpoint) as process:
        process.wait_for(r"listening on " + endpoint.replace(".", r"\."), 20)
        yield process, endpoint


def test_router_routes_put_and_get_between_clients_and_stops_on_sigterm(router) -> None:  # noqa: ANN001
    process, endpoint = router
    received: list[bytes] = []
    with zenoh.open(client_config(endpoint)) as server, zenoh.open(client_config(endpoint)) as user:
        subscriber = server.declare_subscriber("humanfollow/test/topic",
                                               lambda sample: received.append(sample.payload.to_bytes()))
        queryable = server.declare_queryable(
            "humanfollow/test/ask", lambda query: query.reply(query.key_expr, b"answer"))
        process.wait_for(r"client \w+ connected", 5)
        # the subscription has to reach the router before the put does
        assert wait_until(lambda: (user.put("humanfollow/test/topic", b"hello"), bool(received))[1], 5)
        assert received[0] == b"hello"
        replies = list(user.get("humanfollow/test/ask", timeout=2.0))
        assert [reply.ok.payload.to_bytes() for reply in replies if reply.ok] == [b"answer"]
        subscriber.undeclare()
        queryable.undeclare()
    took = process.terminate()
    assert took < 2.0, f"router took {took:.2f} s to stop"
    assert process.process.returncode == 0
    assert "router session closed" in process.output()


def test_router_reports_a_bad_config_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json5"
    bad.write_text('{ mode: "router", listen: { endpoints: ["tcp/127.0.0.1:0"] }, no_such_key: 1 }')
    for config, message in ((bad, "unknown field `no_such_key`"), (tmp_path / "missing.json5", "does not exist")):
        result = subprocess.run(
            [sys.executable, "-m", "deploy.router", "--config", str(config)],
            cwd=ROOT, capture_output=True, text=True, timeout=20)
        assert result.returncode == 2, result.stderr
        assert message in result.stderr


def test_router_exits_1_when_its_port_is_taken(router) -> None:  # noqa: ANN001
    _process, endpoint = router
    result = subprocess.run([sys.executable, "-m", "deploy.router", "--listen", endpoint],
                            cwd=ROOT, capture_output=True, text=True, timeout=20)
    assert result.returncode == 1
    assert "cannot open the router session" in result.stderr


@pytest.mark.parametrize("path", sorted(ZENOH_DIR.glob("*.json5")), ids=lambda path: path.name)
def test_example_configs_are_valid_zenoh_1_10_configs(path: Path) -> None:
    """The wheel rejects unknown keys and values, so loading proves every key is real."""
    config = zenoh.Config.from_file(str(path))
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
