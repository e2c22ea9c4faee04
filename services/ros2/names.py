"""The grammar of ROS 2 on Zenoh: data keys, the sample attachment, liveliness tokens. No I/O.

Facts from ros2/rmw_zenoh (``docs/design.md``, ``liveliness_utils.cpp``, ``attachment_helpers.cpp``)
and eclipse-zenoh/zenoh-plugin-ros2dds (``ros2_utils.rs``), summarised with sources in
``../shared/docs/ros2-wire.md``:

* rmw_zenoh data key: ``<domain>/<topic without outer slashes>/<pkg::msg::dds_::Type_>/<hash>``;
  Jazzy's hash is RIHS01 (REP-2016), Humble's the constant ``TypeHashNotSupported``. A
  subscriber puts ``*`` in the hash segment so that publishers of either distro match.
* zenoh-bridge-ros2dds key: the topic without its leading slash; no type, hash or attachment.
* attachment (rmw_zenoh, on every sample): int64 sequence number, int64 source timestamp (ns
  since the epoch), then the 16-byte publisher GID with its LEB128 length prefix (16), as
  ``zenoh::ext::Serializer`` writes them: 33 bytes, little endian.
* liveliness token: ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/
  <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`` with ``/`` mangled to ``%`` (empty -> ``%``).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass
from typing import Literal

from services.ros2.settings import Distro, Reliability

HUMBLE_HASH = "TypeHashNotSupported"
"""What rmw_zenoh on Humble (no type hashes) puts in the hash segment (ros2/rmw_zenoh PR #388)."""

ADMIN_SPACE = "@ros2_lv"
GID_BYTES = 16
ATTACHMENT_BYTES = 8 + 8 + 1 + GID_BYTES
_ATTACHMENT = struct.Struct(f"<qqB{GID_BYTES}s")

# rmw/types.h enum values, and the profile rmw_zenoh's tokens leave out (qos.cpp's default_qos:
# reliable, volatile, keep_last, depth 42, no deadline, lifespan or lease, automatic liveliness).
RELIABILITY_VALUE = {"reliable": 1, "best_effort": 2}
DEFAULT_RELIABILITY = 1
DEFAULT_DEPTH = 42

EntityKind = Literal["NN", "MP", "MS"]


class WireError(ValueError):
    """A key or attachment that does not follow the grammar."""


def fully_qualified(topic: str, namespace: str = "") -> str:
    """ROS name resolution for plain names: ``cmd_vel`` in ``/robot1`` is ``/robot1/cmd_vel``."""
    if not topic or topic.strip("/") == "" or any(c in topic for c in "*$?# "):
        raise WireError(f"invalid ROS topic name {topic!r}")
    if topic.startswith("/"):
        return "/" + topic.strip("/")
    ns = namespace.strip("/")
    return "/" + "/".join(part for part in (ns, topic.strip("/")) if part)


def dds_type(msgtype: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_``."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def rmw_data_key(domain_id: int, topic: str, msgtype: str, type_hash: str) -> str:
    """The key an rmw_zenoh publisher puts on (``topic`` fully qualified)."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type(msgtype)}/{type_hash}"


def rmw_subscription_key(domain_id: int, topic: str, msgtype: str) -> str:
    """What a subscriber declares: any hash, so Jazzy and Humble publishers both match."""
    return rmw_data_key(domain_id, topic, msgtype, "*")


def bridge_key(topic: str) -> str:
    """The key zenoh-bridge-ros2dds routes to and from a DDS topic (no bridge namespace)."""
    return topic.strip("/")


def type_hash(rihs01: str, distro: Distro) -> str:
    """The hash segment for ``distro``; ``rihs01`` is rosbags' ``typestore.hash_rihs01(msgtype)``."""
    return rihs01 if distro == "jazzy" else HUMBLE_HASH


# --- attachment -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Attachment:
    """The rmw_zenoh sample attachment."""

    sequence: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_BYTES:
            raise WireError(f"a GID has {GID_BYTES} bytes, not {len(self.gid)}")
        return _ATTACHMENT.pack(self.sequence, self.source_timestamp_ns, GID_BYTES, self.gid)

    @classmethod
    def decode(cls, data: bytes | None) -> Attachment:
        """Parse and check an attachment; ``WireError`` if missing or malformed."""
        if data is None:
            raise WireError("no attachment")
        if len(data) != ATTACHMENT_BYTES:
            raise WireError(f"attachment of {len(data)} bytes, expected {ATTACHMENT_BYTES}")
        sequence, stamp, length, gid = _ATTACHMENT.unpack(data)
        if length != GID_BYTES:
            raise WireError(f"GID length prefix {length}, expected {GID_BYTES}")
        if sequence < 0 or stamp < 0:
            raise WireError("negative sequence number or timestamp")
        return cls(sequence, stamp, gid)


def gid_of(token_key: str) -> bytes:
    """A stable 16-byte publisher GID derived from the entity's liveliness key.

    rmw_zenoh hashes the same string with XXH3-128; subscribers only compare GIDs for equality,
    so any stable 16 bytes serve (BLAKE2b-128 here, from the standard library)."""
    return hashlib.blake2b(token_key.encode(), digest_size=GID_BYTES).digest()


# --- liveliness tokens ------------------------------------------------------------------------
def mangle(name: str) -> str:
    """``/`` -> ``%``; the empty name -> ``%`` (so every segment of the token is non-empty)."""
    return name.replace("/", "%") if name else "%"


def qos_segment(depth: int, reliability: Reliability = "reliable") -> str:
    """rmw_zenoh's QoS string, fields equal to its default left empty (durability volatile,
    history keep_last, no deadline, lifespan or liveliness lease: always the default here)."""
    value = RELIABILITY_VALUE[reliability]
    rel = "" if value == DEFAULT_RELIABILITY else str(value)
    dep = "" if depth == DEFAULT_DEPTH else str(depth)
    return f"{rel}::,{dep}:,:,:,,"


@dataclass(frozen=True)
class NodeIdentity:
    """Who declares the tokens: the Zenoh session id, domain, node name and namespace."""

    zid: str
    domain_id: int
    node_name: str
    namespace: str = ""
    enclave: str = "/"
    node_id: int = 0

    def _prefix(self, entity_id: int, kind: EntityKind) -> str:
        ns = "/" + self.namespace.strip("/") if self.namespace.strip("/") else "/"
        return (f"{ADMIN_SPACE}/{self.domain_id}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
                f"{mangle(self.enclave)}/{mangle(ns)}/{mangle(self.node_name)}")

    def node_token(self) -> str:
        return self._prefix(self.node_id, "NN")

    def entity_token(self, entity_id: int, kind: EntityKind, topic: str, msgtype: str, hash_segment: str,
                     depth: int, reliability: Reliability = "reliable") -> str:
        """A publisher (MP) or subscription (MS) token; ``topic`` fully qualified."""
        if kind == "NN":
            raise WireError("a node token has no topic")
        return (f"{self._prefix(entity_id, kind)}/{mangle(topic)}/{mangle(dds_type(msgtype))}/"
                f"{mangle(hash_segment)}/{qos_segment(depth, reliability)}")
