"""What a process listens on, read from the OS's socket table (Linux ``/proc``), not from its logs.

    for socket in listening_sockets(pid):
        assert socket.is_loopback, socket

A TCP socket counts when it is in the LISTEN state; a UDP socket when it is bound to a local port
(UDP has no listen: a bound socket receives whatever reaches that port). A socket belongs to a
process when one of its ``/proc/<pid>/fd`` entries is ``socket:[<inode>]``.
"""

from __future__ import annotations

import ipaddress
import os
import struct
from dataclasses import dataclass
from pathlib import Path

TCP_LISTEN = "0A"
TABLES = ("tcp", "tcp6", "udp", "udp6")


@dataclass(frozen=True)
class BoundSocket:
    protocol: str                # tcp, tcp6, udp, udp6
    address: ipaddress.IPv4Address | ipaddress.IPv6Address
    port: int
    inode: int

    @property
    def is_loopback(self) -> bool:
        address = self.address
        if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
            address = address.ipv4_mapped
        return address.is_loopback

    def __str__(self) -> str:
        return f"{self.protocol} {self.address}:{self.port}"


def _address(hex_address: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """The kernel prints an address as 32-bit words, each the number its bytes make in the host's
    byte order: packing each number back in that order gives the address's bytes."""
    words = [int(hex_address[at:at + 8], 16) for at in range(0, len(hex_address), 8)]
    return ipaddress.ip_address(b"".join(struct.pack("=I", word) for word in words))


def socket_table(proc: Path = Path("/proc")) -> dict[int, BoundSocket]:
    """Every listening TCP and bound UDP socket of the network namespace, by inode."""
    found: dict[int, BoundSocket] = {}
    for protocol in TABLES:
        path = proc / "net" / protocol
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], int(fields[9])
            if protocol.startswith("tcp") and state != TCP_LISTEN:
                continue
            hex_address, hex_port = local.split(":")
            port = int(hex_port, 16)
            if port == 0 or inode == 0:
                continue
            found[inode] = BoundSocket(protocol, _address(hex_address), port, inode)
    return found


def socket_inodes(pid: int, proc: Path = Path("/proc")) -> set[int]:
    """The inodes of the sockets process ``pid`` holds open."""
    inodes = set()
    fd_dir = proc / str(pid) / "fd"
    for entry in os.listdir(fd_dir):
        try:
            target = os.readlink(fd_dir / entry)
        except OSError:  # closed while we looked
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[len("socket:["):-1]))
    return inodes


def listening_sockets(pid: int) -> list[BoundSocket]:
    """The listening (TCP) and bound (UDP) sockets of one process."""
    table = socket_table()
    return sorted((table[inode] for inode in socket_inodes(pid) if inode in table), key=str)


def descendants(pid: int, proc: Path = Path("/proc")) -> list[int]:
    """``pid``'s children, grandchildren ... (from each process's ``stat``)."""
    parents: dict[int, list[int]] = {}
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        parents.setdefault(parent, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        children = parents.get(todo.pop(), [])
        out.extend(children)
        todo.extend(children)
    return out
