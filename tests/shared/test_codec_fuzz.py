"""Property: whatever bytes arrive, decode returns a message or raises DecodeError, nothing else."""

from __future__ import annotations

import contextlib

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shared.codec import DecodeError, decode, encode
from shared.schemas import Box, CameraIntrinsics, RGBDFrame, TargetTrack

_SMALL = CameraIntrinsics(fx=50.0, fy=50.0, cx=4.0, cy=3.0, width=8, height=6)
VALID = [
    encode(RGBDFrame(stamp_ns=5, seq=1, intrinsics=_SMALL, rgb=np.zeros((6, 8, 3), np.uint8),
                     depth=np.ones((6, 8), np.uint16))),
    encode(RGBDFrame(stamp_ns=5, seq=1, intrinsics=_SMALL, rgb=np.zeros((6, 8, 3), np.uint8),
                     depth=np.ones((6, 8), np.uint16)), compress=True),
    encode(TargetTrack(stamp_ns=5, seq=1, frame_seq=1, track_id=0, box=Box(x=0, y=0, w=2, h=2),
                       center=(1.0, 1.0), depth_m=-1.0, psr=1.0, psr_aver=1.0, pl=0, learned=True,
                       latency_ms=0.5)),
]


def _decode_only_typed_error(payload: bytes) -> None:
    with contextlib.suppress(DecodeError):
        decode(payload, max_bytes=1 << 20)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=2048))
def test_random_bytes(payload: bytes) -> None:
    _decode_only_typed_error(payload)


@settings(max_examples=600, deadline=None)
@given(st.sampled_from(VALID), st.data())
def test_mutated_valid_messages(valid: bytes, data: st.DataObject) -> None:
    payload = bytearray(valid)
    for _ in range(data.draw(st.integers(1, 8))):
        position = data.draw(st.integers(0, len(payload) - 1))
        payload[position] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(payload)))
    _decode_only_typed_error(bytes(payload[:cut]) if data.draw(st.booleans()) else bytes(payload))
