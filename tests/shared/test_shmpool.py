"""Large payloads in Zenoh shared memory: when they go there, and the fall-backs to plain bytes."""

from __future__ import annotations

import numpy as np
import pytest
import zenoh

from shared.bus import ZenohBus
from shared.codec import Encoded, encode, encode_parts
from shared.schemas import CameraIntrinsics, RGBDFrame
from shared.settings import BusSettings
from shared.shmpool import SHM_MIN_BYTES, ShmPayloads, _backing_bytes, shm_enabled, write_parts

BIG = bytes(range(256)) * (SHM_MIN_BYTES // 256 + 1)


def test_large_payloads_go_to_shared_memory_small_ones_stay_bytes() -> None:
    pool = ShmPayloads(True, 4 * len(BIG))
    wrapped = pool.wrap(BIG)
    assert isinstance(wrapped, zenoh.ZBytes) and wrapped.as_shm() is not None
    assert wrapped.to_bytes() == BIG
    small = b"x" * (SHM_MIN_BYTES - 1)
    assert pool.wrap(small) is small


def test_disabled_or_too_small_pool_sends_plain_bytes() -> None:
    assert ShmPayloads(False).wrap(BIG) is BIG
    assert ShmPayloads(True, len(BIG) - 1).wrap(BIG) is BIG


def test_full_pool_falls_back_to_bytes_and_counts_it(caplog: pytest.LogCaptureFixture) -> None:
    pool = ShmPayloads(True, 3 * len(BIG))
    held = [pool.wrap(BIG) for _ in range(6)]  # every buffer still referenced: the pool fills up
    in_shm = sum(isinstance(h, zenoh.ZBytes) for h in held)
    assert 1 <= in_shm <= 3 and all(h is BIG for h in held[in_shm:])
    assert pool.fallbacks == 6 - in_shm
    assert sum("pool full" in r.message for r in caplog.records) == 1


def test_config_switch_is_read() -> None:
    config = zenoh.Config()
    assert shm_enabled(config)
    config.insert_json5("transport/shared_memory/enabled", "false")
    assert not shm_enabled(config)


@pytest.mark.integration
@pytest.mark.parametrize("pool_bytes", [32 << 20, 0, 1 << 20], ids=["shm", "implicit", "pool-too-small"])
def test_frames_cross_a_real_session_whatever_the_pool(free_port: int, pool_bytes: int) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    intrinsics = CameraIntrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)
    rng = np.random.default_rng(3)
    frames = [RGBDFrame(stamp_ns=i, seq=i, intrinsics=intrinsics,
                        rgb=rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
                        depth=rng.integers(0, 9000, (480, 640), dtype=np.uint16)) for i in range(3)]
    with ZenohBus(BusSettings(listen=(endpoint,)), shm_pool_bytes=pool_bytes) as sender, \
            ZenohBus(BusSettings(connect=(endpoint,))) as receiver, receiver.queue(receiver.keys.frames) as inbox, \
                sender.publisher(sender.keys.frames, reliable=True) as publisher:
        assert publisher.wait_for_subscribers(5.0)
        for frame in frames:
            publisher.put(frame)
        got = [inbox.get(5.0) for _ in frames]
    assert [g.seq for g in got if g is not None] == [0, 1, 2]
    for sent, received in zip(frames, got):
        assert np.array_equal(sent.rgb, received.rgb) and np.array_equal(sent.depth, received.depth)


def _written(encoded: Encoded) -> bytes:
    buffer = zenoh.shm.ShmProvider.default_backend(1 << 20).alloc(encoded.size, zenoh.shm.GarbageCollect())
    write_parts(buffer, encoded)
    return zenoh.ZBytes(buffer).to_bytes()


def _view(source: bytes | bytearray, start: int, shape: tuple[int, ...], dtype: type = np.uint8) -> np.ndarray:
    count = int(np.prod(shape))
    return np.frombuffer(memoryview(source)[start:], dtype, count).reshape(shape)


@pytest.mark.parametrize("prefix, suffix", [(52, 0), (52, 3), (52, 40), (400, 0)],
                         ids=["like-cdr", "suffix-in-gap", "suffix-past-gap", "prefix-past-head"])
def test_parts_written_to_shared_memory_are_the_joined_payload(prefix: int, suffix: int) -> None:
    """Bodies that are views of received bytes are placed whole, spilling over neighbours that are
    written after them; where a spill would not be overwritten, the body is copied alone."""
    intrinsics = CameraIntrinsics(fx=50.0, fy=50.0, cx=10.0, cy=7.0, width=21, height=15)
    rng = np.random.default_rng(5)
    colour = bytes(rng.integers(0, 256, prefix + 21 * 15 * 3 + suffix, dtype=np.uint8))  # 945: a 15-byte gap
    depth = bytearray(rng.integers(0, 256, prefix + 21 * 15 * 2, dtype=np.uint8))
    frame = RGBDFrame(stamp_ns=1, seq=2, intrinsics=intrinsics, rgb=_view(colour, prefix, (15, 21, 3)),
                      depth=_view(depth, prefix, (15, 21), np.uint16))
    encoded = encode_parts(frame)
    assert _backing_bytes(encoded.bodies[0][1]) == (colour, prefix)
    assert _written(encoded) == encode(frame)
    plain = frame.model_copy(update={"rgb": frame.rgb.copy(), "depth": frame.depth.copy()})
    assert _backing_bytes(encode_parts(plain).bodies[0][1]) is None and _written(encode_parts(plain)) == encode(plain)


def test_frames_go_to_shared_memory_in_parts() -> None:
    pool = ShmPayloads(True, 8 << 20)
    frame = RGBDFrame(stamp_ns=1, seq=2, intrinsics=CameraIntrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0,
                                                                     width=640, height=480),
                      rgb=np.full((480, 640, 3), 7, np.uint8), depth=np.full((480, 640), 900, np.uint16))
    wrapped = pool.wrap_encoded(encode_parts(frame))
    assert isinstance(wrapped, zenoh.ZBytes) and wrapped.as_shm() is not None and wrapped.to_bytes() == encode(frame)
    small = encode_parts(frame.model_copy(update={"rgb": frame.rgb[:8, :8], "depth": None, "intrinsics":
                                                  frame.intrinsics.model_copy(update={"width": 8, "height": 8})}))
    assert pool.wrap_encoded(small) == small.join() and ShmPayloads(False).wrap_encoded(encode_parts(frame)) == \
        encode(frame)


@pytest.mark.integration
def test_a_lazy_latest_subscription_reads_a_frame_whole_and_skips_one_unread(free_port: int) -> None:
    """``latest(topic, lazy=True)`` keeps the payload in Zenoh's buffer (shared memory here) until it
    is read; ``skip`` is asked with the payload's size and drops it unread."""
    endpoint = f"tcp/127.0.0.1:{free_port}"
    intrinsics = CameraIntrinsics(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)
    rng = np.random.default_rng(4)
    frame = RGBDFrame(stamp_ns=1, seq=1, intrinsics=intrinsics, rgb=rng.integers(0, 256, (480, 640, 3), np.uint8),
                      depth=rng.integers(0, 9000, (480, 640), dtype=np.uint16))
    sizes: list[int] = []

    def skip_all(size: int) -> bool:
        sizes.append(size)
        return True

    with ZenohBus(BusSettings(listen=(endpoint,))) as sender, ZenohBus(BusSettings(connect=(endpoint,))) as receiver, \
            receiver.latest(receiver.keys.frames, lazy=True) as latest, \
            sender.publisher(sender.keys.frames, reliable=True) as publisher:
        assert publisher.wait_for_subscribers(5.0)
        publisher.put(frame)
        assert latest.get(5.0, skip=skip_all) is None
        publisher.put(frame.model_copy(update={"seq": 2}))
        got = latest.get(5.0, skip=lambda size: False)
    assert sizes == [len(encode(frame))] and latest.skipped == 1
    assert got is not None and got.seq == 2 and latest.last_size == sizes[0]
    assert np.array_equal(got.rgb, frame.rgb) and np.array_equal(got.depth, frame.depth)
