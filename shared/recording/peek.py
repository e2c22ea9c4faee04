"""Stamp or sequence number of a payload without decoding its arrays (``shared.codec.peek_header``).

Used where only ``stamp_ns``/``seq`` matter (recorder, lockstep replay) and a full validated
decode of a 1 MB frame would be wasted work. A recorder keeps even undecodable payloads, so a
payload without a readable header gets ``default`` rather than an error.
"""

from __future__ import annotations

from typing import Literal

from shared.codec import DecodeError, peek_header


def peek_int(payload: bytes, field: Literal["stamp_ns", "seq"], default: int = 0) -> int:
    """``field`` of ``payload``'s header; ``default`` if the header cannot be read."""
    try:
        header = peek_header(payload)
    except DecodeError:
        return default
    return header.stamp_ns if field == "stamp_ns" else header.seq
