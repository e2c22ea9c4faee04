"""Zenoh endpoints: which stay on this machine, and what a listener beyond it must have.

    is_loopback("tcp/127.0.0.1:7447")             # True
    is_loopback("tls/0.0.0.0:7447")               # False: every interface
    exposure_problems(["tcp/0.0.0.0:7447"], ...)  # ['tcp/0.0.0.0:7447 is not TLS', ...]

A session listening beyond loopback can be reached by anyone on the network, so it must accept
only TLS (or QUIC, which is TLS), only authenticated users, and apply an access control list:
otherwise any host on the LAN can publish a velocity command. Routers (``deploy.router``) and
services (``shared.bus``) refuse to start such a listener without the three.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable

LOCAL_PROTOCOLS = ("unixsock-stream", "unixpipe", "vsock")   # never reachable from the network
ENCRYPTED_PROTOCOLS = ("tls", "quic")
LOOPBACK_NAMES = ("localhost",)

LOOPBACK_LISTEN = {"peer": "tcp/127.0.0.1:0", "router": "tcp/127.0.0.1:7447"}
"""What a peer or router listens on when nothing says otherwise (Zenoh itself: every interface)."""


def split_endpoint(endpoint: str) -> tuple[str, str]:
    """``proto/address[?metadata][#config]`` -> (protocol, address)."""
    protocol, _, rest = endpoint.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]
    return protocol.lower(), address


def endpoint_host(endpoint: str) -> str:
    """The host part of an IP endpoint: ``tcp/[::1]:7447`` -> ``::1``."""
    _protocol, address = split_endpoint(endpoint)
    host = address.rsplit(":", 1)[0] if ":" in address else address
    return host[1:-1] if host.startswith("[") and host.endswith("]") else host


def is_loopback(endpoint: str) -> bool:
    """True when only this machine can reach the endpoint (loopback address or a local socket)."""
    protocol, _address = split_endpoint(endpoint)
    if protocol in LOCAL_PROTOCOLS:
        return True
    host = endpoint_host(endpoint)
    if host.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def exposure_problems(listen: Iterable[str], *, authenticated: bool, acl_enabled: bool,
                      multicast: bool = False) -> list[str]:
    """Why these listeners must not run (empty when they are all loopback or all protected).

    Multicast scouting counts as a listener beyond loopback: it answers on every interface
    with the session's endpoints."""
    endpoints = list(listen)
    exposed = [endpoint for endpoint in endpoints if not is_loopback(endpoint)]
    if not exposed and not multicast:
        return []
    problems = [f"{endpoint} is not TLS" for endpoint in endpoints
                if split_endpoint(endpoint)[0] not in ENCRYPTED_PROTOCOLS and not is_loopback(endpoint)]
    if multicast:
        problems.append("multicast scouting is on (it answers on every interface)")
    if not authenticated:
        problems.append("no user/password dictionary (transport.auth.usrpwd.dictionary_file)")
    if not acl_enabled:
        problems.append("no access control (access_control.enabled)")
    return problems


EXPOSURE_HINT = ("a deployment across machines needs TLS, per-service credentials and the ACL: "
                 "make them with `python -m deploy.secure init --out DIR` and run "
                 "`humanfollow up PROFILE --secure DIR`; or listen on 127.0.0.1")
