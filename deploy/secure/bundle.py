"""A robot's secure deployment on disk: the CA, the router's files, one folder per role.

    DIR/ca.pem, DIR/ca-key.pem          the robot's CA (keep the key offline once done)
    DIR/router/router.json5             TLS-only listener, mutual TLS, passwords, the ACL
    DIR/router/router.pem, router-key.pem, credentials.txt, ca.pem
    DIR/<role>/<role>.json5             client mode, the CA, the role's certificate and password
    DIR/<role>/<role>.pem, <role>-key.pem, ca.pem

Each folder is self-contained: copy ``DIR/motion`` to the machine (or mount it into the
container) that runs motion and nothing else. The paths written into the json5 files are under
``install_dir`` (default: ``DIR`` itself), so a bundle made here can name the paths it will
have elsewhere, e.g. ``/etc/humanfollow`` in a container. Private keys and the files holding
passwords are created mode 0600.
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from deploy.secure.acl import access_control
from deploy.secure.pki import CertificateAuthority
from deploy.secure.roles import CLIENT_ROLES

DEFAULT_HOSTS = ("localhost", "127.0.0.1", "::1")
DEFAULT_PORT = 7447


class BundleError(ValueError):
    """The output folder cannot be used."""


@dataclass(frozen=True)
class BundleRequest:
    out: Path
    robot_id: str = "robot1"
    hosts: tuple[str, ...] = DEFAULT_HOSTS      # the router's names (DEFAULT_HOSTS are always added)
    listen: str = f"tls/127.0.0.1:{DEFAULT_PORT}"  # the router's endpoint (loopback by default)
    install_dir: Path | None = None             # where DIR will be at run time
    force: bool = False


def router_config_path(out: Path) -> Path:
    return out / "router" / "router.json5"


def service_config_path(out: Path, role: str) -> Path:
    return out / role / f"{role}.json5"


def _write(path: Path, data: bytes | str, private: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode() if isinstance(data, str) else data
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    descriptor = os.open(path, flags, 0o600 if private else 0o644)
    with os.fdopen(descriptor, "wb") as stream:
        stream.write(raw)
    os.chmod(path, 0o600 if private else 0o644)


def _json5(header: str, config: dict[str, Any]) -> str:
    lines = "".join(f"// {line}\n" for line in header.splitlines())
    return lines + json.dumps(config, indent=2) + "\n"


def _connect_endpoint(request: BundleRequest) -> str:
    port = request.listen.rsplit(":", 1)[1]
    host = request.hosts[0]
    return f"tls/{f'[{host}]' if ':' in host else host}:{port}"


def router_config(request: BundleRequest, base: Path) -> dict[str, Any]:
    folder = base / "router"
    return {
        "mode": "router",
        "listen": {"endpoints": [request.listen]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tls": {"listen_certificate": str(folder / "router.pem"),
                        "listen_private_key": str(folder / "router-key.pem"),
                        "root_ca_certificate": str(folder / "ca.pem"),
                        "enable_mtls": True},
            },
            "auth": {"usrpwd": {"dictionary_file": str(folder / "credentials.txt")}},
        },
        "access_control": access_control(request.robot_id),
    }


def service_config(request: BundleRequest, base: Path, role: str, password: str) -> dict[str, Any]:
    folder = base / role
    return {
        "mode": "client",
        "connect": {"endpoints": [_connect_endpoint(request)]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tls": {"root_ca_certificate": str(folder / "ca.pem"),
                        "connect_certificate": str(folder / f"{role}.pem"),
                        "connect_private_key": str(folder / f"{role}-key.pem"),
                        "enable_mtls": True, "verify_name_on_connect": True},
            },
            "auth": {"usrpwd": {"user": role, "password": password}},
        },
    }


def make_bundle(request: BundleRequest) -> dict[str, str]:
    """Write the whole bundle; return the password of each role (also in the files)."""
    out = request.out
    if out.exists() and any(out.iterdir()) and not request.force:
        raise BundleError(f"{out} is not empty (--force replaces its files)")
    base = (request.install_dir or out).resolve()
    ca = CertificateAuthority(request.robot_id)
    _write(out / "ca.pem", ca.certificate_pem)
    _write(out / "ca-key.pem", ca.private_key_pem, private=True)

    passwords = {role: secrets.token_urlsafe(24) for role in CLIENT_ROLES}
    # the robot's own services reach the router as localhost: always valid for it too
    server = ca.issue_server(list(dict.fromkeys((*request.hosts, *DEFAULT_HOSTS))))
    router = out / "router"
    _write(router / "ca.pem", ca.certificate_pem)
    _write(router / "router.pem", server.certificate)
    _write(router / "router-key.pem", server.private_key, private=True)
    _write(router / "credentials.txt", "".join(f"{role}:{pw}\n" for role, pw in passwords.items()),
           private=True)
    _write(router_config_path(out), _json5(
        f"humanfollow router of robot {request.robot_id}: TLS only, mutual TLS, one user per role,\n"
        "least-privilege ACL (deploy/secure/roles.py). Generated by python -m deploy.secure init.",
        router_config(request, base)), private=True)

    for role, password in passwords.items():
        issued = ca.issue_client(role)
        folder = out / role
        _write(folder / "ca.pem", ca.certificate_pem)
        _write(folder / f"{role}.pem", issued.certificate)
        _write(folder / f"{role}-key.pem", issued.private_key, private=True)
        _write(service_config_path(out, role), _json5(
            f"Zenoh settings of the {role} role of robot {request.robot_id} (HF_ZENOH_CONFIG).\n"
            "Generated by python -m deploy.secure init; the password and key are this role's only.",
            service_config(request, base, role, password)), private=True)
    return passwords
