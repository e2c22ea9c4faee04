"""Bad payloads for the bad-input suites: garbage, truncations, and schema-invalid values (NaN, inf).

Every payload here must fail to decode (``shared.codec``), so a consumer has to count each one as
rejected; schema-*valid* implausible values are built by each suite from the real message types.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shared.codec import DecodeError, decode, encode
from shared.schemas import Message
from tests.shared.payloads import tamper


def garbage(seed: int = 14) -> list[bytes]:
    rng = np.random.default_rng(seed)
    return [b"", b"\x00", b"\xc1garbage", b"\x93not a message", rng.bytes(64), rng.bytes(4096)]


def truncations(message: Message) -> list[bytes]:
    payload = encode(message)
    cuts = sorted({1, 4, 8, 16, len(payload) // 3, len(payload) // 2, len(payload) - 1})
    return [payload[:n] for n in cuts if 0 < n < len(payload)]


def non_finite(message: Message, *fields: str) -> list[bytes]:
    """``message`` with each of ``fields`` (``box.w`` for nested ones) set to NaN, inf and -inf."""
    out = []
    for field in fields:
        for value in (math.nan, math.inf, -math.inf):
            dumped: dict[str, Any] = message.model_dump()
            target = dumped
            *parents, leaf = field.split(".")
            for parent in parents:
                target = target[parent]
            if isinstance(target[leaf], (tuple, list)):
                target[leaf] = [value] * len(target[leaf])
            else:
                target[leaf] = value
            out.append(tamper(message, **{k: v for k, v in dumped.items() if k != "type"}))
    return out


def undecodable(message: Message, *non_finite_fields: str) -> list[bytes]:
    """Garbage, truncations of ``message`` and its NaN/inf variants; checked to fail decoding."""
    payloads = garbage() + truncations(message) + non_finite(message, *non_finite_fields)
    for payload in payloads:
        try:
            decode(payload, type(message))
        except DecodeError:
            continue
        raise AssertionError(f"a bad payload decoded: {payload[:40]!r}")
    return payloads
