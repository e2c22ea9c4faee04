"""Safe defaults without a network: session modes and listeners, the checks on exposed listeners,
the launcher's rules, the bundle of ``deploy.secure init`` and its role table."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml
import zenoh
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from pydantic import ValidationError

from deploy.launcher import LaunchSettings, plan
from deploy.profiles import ProfileError, load_profiles
from deploy.router import RouterConfigError, RouterSettings, build_config
from deploy.secure.__main__ import main as secure_main
from deploy.secure.bundle import BundleRequest, make_bundle, router_config_path, service_config_path
from deploy.secure.roles import BY_NAME, CLIENT_ROLES, ROLES, publishers_of, readers_of
from shared.bus import BusError, ExposedError, zenoh_config
from shared.endpoints import exposure_problems, is_loopback
from shared.keys import Keys
from shared.settings import BusSettings, add_bus_arguments, bus_settings_from_args
from tests.deploy.test_deploy_compose import compose_schema
from tests.procs import ROOT


def listen_of(config: zenoh.Config) -> object:
    return json.loads(config.get_json("listen/endpoints"))


def mode_of(config: zenoh.Config) -> str:
    return json.loads(config.get_json("mode"))


def from_flags(*argv: str, env: dict[str, str] | None = None) -> BusSettings:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser)
    return bus_settings_from_args(parser.parse_args(argv), env=env or {})


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bundle") / "robot1"
    make_bundle(BundleRequest(out=out, hosts=("localhost", "robot1.local", "127.0.0.2")))
    return out


# --- sessions: mode and listeners -------------------------------------------------------------
def test_connecting_makes_a_client_that_listens_nowhere() -> None:
    config = zenoh_config(from_flags("--connect", "tcp/127.0.0.1:7447"))
    assert (mode_of(config), listen_of(config)) == ("client", [])


def test_no_flags_make_a_peer_listening_on_loopback_only() -> None:
    config = zenoh_config(from_flags())
    assert (mode_of(config), listen_of(config)) == ("peer", ["tcp/127.0.0.1:0"])
    config = zenoh_config(from_flags("--mode", "peer", "--connect", "tcp/127.0.0.1:7447"))
    assert (mode_of(config), listen_of(config)) == ("peer", ["tcp/127.0.0.1:0"])


def test_a_config_files_mode_counts_and_a_flag_or_the_environment_overrides_it(tmp_path: Path) -> None:
    file = tmp_path / "client.json5"
    file.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:7447"] }, '
                    'listen: { endpoints: ["tcp/0.0.0.0:0"] } }')
    config = zenoh_config(from_flags("--zenoh-config", str(file)))
    assert (mode_of(config), listen_of(config)) == ("client", [])  # a client's listeners are dropped
    with pytest.raises(BusError, match="a client never listens"):
        zenoh_config(from_flags("--zenoh-config", str(file), "--listen", "tcp/127.0.0.1:0"))
    peer = tmp_path / "peer.json5"
    peer.write_text('{ mode: "peer", connect: { endpoints: ["tcp/127.0.0.1:7447"] } }')
    assert mode_of(zenoh_config(from_flags("--zenoh-config", str(peer)))) == "peer"
    assert mode_of(zenoh_config(from_flags("--zenoh-config", str(peer), "--mode", "client"))) == "client"
    assert mode_of(zenoh_config(from_flags("--zenoh-config", str(peer), env={"HF_ZENOH_MODE": "client"}))) \
        == "client"


def test_a_client_told_to_listen_is_a_usage_error() -> None:
    with pytest.raises(ValidationError, match="a client never listens"):
        from_flags("--mode", "client", "--listen", "tcp/127.0.0.1:0")


def test_a_listener_beyond_loopback_needs_tls_passwords_and_acl(bundle: Path) -> None:
    # names beyond loopback only: the config is refused before any socket opens (no address literal
    # other than loopback in the tests)
    for endpoint in ("tcp/robot1.local:7447", "tcp/router:7447"):
        with pytest.raises(ExposedError, match="is not TLS"):
            zenoh_config(from_flags("--listen", endpoint))
    # a peer with the role's TLS files and a password but no dictionary or ACL: still refused
    with pytest.raises(ExposedError, match="no user/password dictionary.*no access control"):
        zenoh_config(from_flags("--mode", "peer", "--listen", "tls/robot1.local:7447",
                                "--zenoh-config", str(service_config_path(bundle, "viewer"))))
    assert listen_of(zenoh_config(from_flags("--listen", "tcp/127.0.0.1:7450"))) == ["tcp/127.0.0.1:7450"]
    with pytest.raises(ExposedError, match="multicast scouting is on"):
        zenoh_config(from_flags("--multicast-scouting"))


@pytest.mark.parametrize("endpoint,loopback", [
    ("tcp/127.0.0.1:7447", True), ("tls/localhost:7447", True), ("tcp/[::1]:7447", True),
    ("udp/127.0.0.2:7447", True), ("unixsock-stream//tmp/zenoh.sock", True),
    ("tls/robot1.local:7447#iface=eth0", False), ("tcp/router:7447", False),
])
def test_loopback_endpoints(endpoint: str, loopback: bool) -> None:
    assert is_loopback(endpoint) is loopback


def test_exposure_problems_name_what_is_missing() -> None:
    assert exposure_problems(["tcp/127.0.0.1:7447"], authenticated=False, acl_enabled=False) == []
    assert exposure_problems(["tls/0.0.0.0:7447"], authenticated=True, acl_enabled=True) == []
    assert len(exposure_problems(["tcp/0.0.0.0:7447"], authenticated=False, acl_enabled=False)) == 3


# --- the router --------------------------------------------------------------------------------
def test_the_default_router_listens_on_loopback() -> None:
    assert listen_of(build_config(RouterSettings())) == ["tcp/127.0.0.1:7447"]


def test_the_router_refuses_an_unprotected_network_listener_and_accepts_the_bundle(
        bundle: Path, tmp_path: Path) -> None:
    with pytest.raises(RouterConfigError, match="refusing to listen beyond loopback"):
        build_config(RouterSettings(listen=("tcp/0.0.0.0:7447",)))
    silent = tmp_path / "silent.json5"   # says nothing about scouting: Zenoh would turn multicast on
    silent.write_text('{ mode: "router" }')
    config = build_config(RouterSettings(config_file=silent))
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert listen_of(config) == ["tcp/127.0.0.1:7447"]
    loud = tmp_path / "loud.json5"
    loud.write_text('{ mode: "router", scouting: { multicast: { enabled: true } } }')
    with pytest.raises(RouterConfigError, match="multicast scouting is on"):
        build_config(RouterSettings(config_file=loud))
    secure = build_config(RouterSettings(config_file=router_config_path(bundle), listen=("tls/0.0.0.0:7447",)))
    assert listen_of(secure) == ["tls/0.0.0.0:7447"]
    result = subprocess.run([sys.executable, "-m", "deploy.router", "--listen", "tcp/0.0.0.0:7447"],
                            cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert result.returncode == 2 and "deploy.secure init" in result.stderr


# --- the launcher ------------------------------------------------------------------------------
def test_the_launcher_lets_other_machines_in_only_with_a_secure_bundle(bundle: Path) -> None:
    with pytest.raises(ValidationError, match="needs --secure"):
        LaunchSettings(profile="sim", bind="0.0.0.0")
    with pytest.raises(ValidationError, match="not a bundle of robot 'robot2'"):
        LaunchSettings(profile="sim", secure=bundle, robot_id="robot2")
    settings = LaunchSettings(profile="sim", bind="0.0.0.0", secure=bundle)
    router, *services = plan(settings, load_profiles())
    assert router.argv[-1] == "tls/0.0.0.0:7447" and str(router_config_path(bundle)) in router.argv
    for service in services:
        assert service.env["HF_ZENOH_CONFIG"] == str(service_config_path(bundle, service.name).resolve())
        assert service.env["HF_ZENOH_CONNECT"] == "tls/localhost:7447"


def test_a_service_without_a_role_gets_no_credential(bundle: Path, tmp_path: Path) -> None:
    profiles = tmp_path / "profiles.yaml"
    profiles.write_text("profiles:\n  p:\n    description: x\n    services:\n"
                        "      other: {module: services.monitor}\n")
    with pytest.raises(ProfileError, match="no credential for service 'other'"):
        plan(LaunchSettings(profile="p", secure=bundle), load_profiles(profiles))


# --- the bundle --------------------------------------------------------------------------------
def test_the_bundle_is_a_ca_a_router_and_one_private_folder_per_role(bundle: Path) -> None:
    ca = x509.load_pem_x509_certificate((bundle / "ca.pem").read_bytes())
    router = x509.load_pem_x509_certificate((bundle / "router" / "router.pem").read_bytes())
    router.verify_directly_issued_by(ca)
    names = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert names.get_values_for_type(x509.DNSName) == ["localhost", "robot1.local"]
    assert [str(a) for a in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.2", "127.0.0.1", "::1"]
    for role in CLIENT_ROLES:
        certificate = x509.load_pem_x509_certificate((bundle / role / f"{role}.pem").read_bytes())
        certificate.verify_directly_issued_by(ca)
        assert certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == role
        usage = certificate.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert list(usage) == [ExtendedKeyUsageOID.CLIENT_AUTH]
        for private in (f"{role}-key.pem", f"{role}.json5"):
            assert (bundle / role / private).stat().st_mode & 0o077 == 0
        zenoh.Config.from_file(str(service_config_path(bundle, role)))  # Zenoh 1.10 knows every key
    for private in ("ca-key.pem", "router/router-key.pem", "router/credentials.txt", "router/router.json5"):
        assert (bundle / private).stat().st_mode & 0o077 == 0
    assert not (bundle / "router" / "ca-key.pem").exists()
    lines = (bundle / "router" / "credentials.txt").read_text().splitlines()
    assert [line.split(":")[0] for line in lines] == list(CLIENT_ROLES)
    assert len({line.split(":", 1)[1] for line in lines}) == len(lines)  # a password per role


def test_the_cli_refuses_a_non_empty_folder_and_a_plain_listener(bundle: Path, tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert secure_main(["init", "--out", str(bundle)]) == 2
    assert secure_main(["init", "--out", str(tmp_path / "new"), "--listen", "tcp/0.0.0.0:7447"]) == 2
    assert secure_main(["roles"]) == 0
    assert "| `motion` | `motion/cmd_vel` | `tracker/track`, `camera/frame` |" in capsys.readouterr().out


# --- the role table ----------------------------------------------------------------------------
def test_least_privilege_in_the_table() -> None:
    assert publishers_of("cmd_vel") == {"motion"}
    assert publishers_of("target_init") == {"reid", "operator"}
    assert publishers_of("reacquired") == {"reid"}
    assert {role.name for role in ROLES if "tracker_init" in role.asks} == {"reid", "operator"}
    assert {role.name for role in ROLES if "enrol" in role.asks} == {"operator"}
    assert readers_of("frames") == {"tracker", "reid", "motion", "recorder", "viewer", "operator"}  # motion: obstacles
    assert readers_of("gallery") == {"recorder"}
    viewer = BY_NAME["viewer"]
    assert (viewer.puts, viewer.serves, viewer.asks) == ((), (), ())
    assert set(BY_NAME["replay"].puts) == {"frames", "ground_truth", "odometry", "slam_pose"}


def test_every_topic_of_keys_py_has_a_publisher_and_a_reader() -> None:
    keys = Keys("robot1")
    topics = [name for name in dir(Keys) if isinstance(getattr(Keys, name), property)
              and hasattr(getattr(keys, name), "schema") and "*" not in getattr(keys, name).key]
    assert len(topics) >= 10  # a new topic in keys.py needs its publishers and readers in roles.py
    for name in topics:
        assert publishers_of(name), f"no role publishes {name}"
        assert readers_of(name) - {"recorder"} or name in ("gallery", "ground_truth", "contact"), f"nobody reads {name}"
    services = [name for name in dir(Keys) if isinstance(getattr(Keys, name), property)
                and hasattr(getattr(keys, name), "request")]
    for name in services:
        assert [role for role in ROLES if name in role.serves], f"no role answers {name}"


# --- compose -----------------------------------------------------------------------------------
def test_the_compose_overlay_gives_each_container_its_own_role_only(tmp_path: Path) -> None:
    base = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    overlay = yaml.safe_load((ROOT / "deploy" / "compose.secure.yml").read_text())
    schema = compose_schema()
    validator = jsonschema.validators.validator_for(schema)(schema)
    assert not list(validator.iter_errors(overlay))
    installed = Path("/etc/humanfollow")
    make_bundle(BundleRequest(out=tmp_path / "b", install_dir=installed, hosts=("router",),
                              listen="tls/0.0.0.0:7447"))
    router = overlay["services"]["router"]
    mounted = {volume.rsplit(":", 2)[1] for volume in router["volumes"]}
    config = router["command"][router["command"].index("--config") + 1]  # the project image's router
    assert Path(config).parent.as_posix() in mounted
    assert config == router_config_path(installed).as_posix()
    for name in base["services"]:
        if name == "router":
            continue
        assert name in CLIENT_ROLES, f"compose service {name} has no role in deploy/secure/roles.py"
        service = overlay["services"][name]
        assert service["environment"]["HF_ZENOH_CONFIG"] == service_config_path(installed, name).as_posix()
        assert service["environment"]["HF_ZENOH_CONNECT"] == "tls/router:7447"
        assert [volume.rsplit(":", 2)[1] for volume in service["volumes"]] == [f"/etc/humanfollow/{name}"]
        assert service["volumes"][0].rsplit(":", 2)[0].endswith(f"}}/{name}")
        text = service_config_path(tmp_path / "b", name).read_text()
        assert f'"/etc/humanfollow/{name}/{name}-key.pem"' in text and "tls/router:7447" in text


def test_the_docs_table_is_the_codes() -> None:
    from deploy.secure.roles import markdown_table
    assert markdown_table() in (ROOT / "docs" / "security.md").read_text()
