"""Frame latency between two processes over Zenoh: encode, put, receive, decode.

    python -m lab.bus.bench [--frames 300] [--rate 30] [--shm-pool-mb 32]

Publishes 640×480 RGB + uint16 depth ``RGBDFrame``s at ``--rate`` Hz to a receiver process (a
latest-only subscriber, as the tracker uses) and prints the median and p99 latency, raw and
compressed: from the call of ``Publisher.put`` (encode, copy into shared memory, Zenoh put) to
the end of ``decode`` on the receiver. Both processes read CLOCK_MONOTONIC, which Linux shares
across processes, so the receiver's times and the sender's are compared directly. The column
*from stamp* starts earlier, at ``stamp_ns``, and also counts building the message
(``model_copy``), which a camera does between capture and publishing.

The second table splits each frame's latency: *put* is ``Publisher.put`` (encode, copy into
shared memory, Zenoh put) on the sender; *arrive* runs from the start of ``put`` to the payload
reaching the subscription (``put``, Zenoh transport and ``ZBytes.to_bytes``); *wake* is the handoff from Zenoh's
callback thread to the reading thread; *decode* is ``shared.codec.decode``. *encode* alone (part
of *put*) is timed in a separate pass of ``ENCODE_PASS_FRAMES`` frames at the same rate.
``--shm-pool-mb 0`` leaves large payloads to Zenoh's implicit shared memory, for comparison.

The third table shows what waking from idle costs on this machine: ``encode`` and ``decode`` of
one frame timed back to back (warm caches) and after sleeping one frame period, as every frame of
a 30 Hz stream does. ``--busy-wait`` makes the sender spin until each frame is due instead of
sleeping, so its caches stay warm: the difference in *put* is the sender's share of that cost.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from typing import Any

import numpy as np

from shared.bus import SHM_POOL_BYTES, ZenohBus
from shared.codec import decode, encode
from shared.delivery import Decoder, Latest, Payload
from shared.geometry import kinect_intrinsics
from shared.runtime import GIL_SWITCH_INTERVAL_S
from shared.schemas import RGBDFrame
from shared.settings import BusSettings, free_tcp_port

VGA = kinect_intrinsics()
STAGES = ("encode", "put", "arrive", "wake", "decode")
ENCODE_PASS_FRAMES = 60


def synthetic_frame(seq: int) -> RGBDFrame:
    """A frame with image-like content (gradients and noise) so compression is realistic."""
    rng = np.random.default_rng(seq)
    y, x = np.mgrid[0:480, 0:640]
    rgb = np.stack([(x + seq) % 256, y % 256, (x ^ y) % 256], -1).astype(np.uint8)
    rgb = np.clip(rgb + rng.integers(0, 8, rgb.shape), 0, 255).astype(np.uint8)
    depth = (1500 + 2 * x + rng.integers(0, 10, x.shape)).astype(np.uint16)
    return RGBDFrame(stamp_ns=0, seq=seq, intrinsics=VGA, rgb=rgb, depth=depth)


class _TimedDecoder(Decoder[RGBDFrame]):
    """``Decoder`` noting when the last decode started and ended (on the reading thread)."""

    started_ns = 0
    ended_ns = 0

    def __call__(self, key: str, payload: bytes) -> RGBDFrame | None:
        self.started_ns = time.monotonic_ns()
        message = super().__call__(key, payload)
        self.ended_ns = time.monotonic_ns()
        return message


class _TimedLatest(Latest[RGBDFrame]):
    """The bus's latest-only subscription, noting when the last payload arrived."""

    arrived_ns = 0

    def offer(self, key: str, payload: bytes | Payload) -> None:
        self.arrived_ns = time.monotonic_ns()
        super().offer(key, payload)


def receive(endpoint: str, count: int) -> None:
    """Receiver process: one JSON list per frame of [seq, arrived, decode started, decode ended]
    (CLOCK_MONOTONIC ns)."""
    rows: list[list[int]] = []
    with ZenohBus(BusSettings(connect=(endpoint,))) as bus:
        topic = bus.keys.frames
        decoder = _TimedDecoder(topic.schema, bus.rejects, bus.max_message_bytes)
        frames = _TimedLatest(decoder)
        with bus._raw_subscriber(topic.key, frames.offer):  # what bus.latest() does, with timing
            print("ready", flush=True)
            while len(rows) < count:
                frame = frames.get(timeout=5.0)
                if frame is None:
                    break
                rows.append([frame.seq, frames.arrived_ns, decoder.started_ns, decoder.ended_ns])
    print(json.dumps(rows), flush=True)


def _encode_times(pool: list[RGBDFrame], frames: int, rate: float, compress: bool) -> np.ndarray:
    """``encode`` alone (ms), paced like the run, in its own pass: timing it during the run would
    add a second encode per frame to the sender's load."""
    times = np.zeros(frames)
    for seq in range(frames):
        time.sleep(1.0 / rate)
        frame = pool[seq % len(pool)].model_copy(update={"seq": seq, "stamp_ns": time.monotonic_ns()})
        before = time.perf_counter()
        encode(frame, compress=compress)
        times[seq] = (time.perf_counter() - before) * 1e3
    return times


def wake_cost(rate: float, repeats: int = 60) -> dict[str, tuple[float, float]]:
    """Median ms of ``encode`` and ``decode`` of one raw frame: (back to back, after a 1/rate sleep)."""
    frame = synthetic_frame(0)
    payload = encode(frame)
    steps = {"encode": lambda: encode(frame), "decode": lambda: decode(payload, RGBDFrame)}
    result = {}
    for name, step in steps.items():
        warm, cold = np.zeros(repeats), np.zeros(repeats)
        for i in range(repeats):
            time.sleep(1.0 / rate)
            for times in (cold, warm):  # the first call after the sleep is the cold one
                before = time.perf_counter()
                step()
                times[i] = (time.perf_counter() - before) * 1e3
        result[name] = (float(np.median(warm)), float(np.median(cold)))
    return result


def _wait_until(due: float, busy: bool) -> None:
    if busy:
        while time.monotonic() < due:
            pass
    else:
        time.sleep(max(0.0, due - time.monotonic()))


def run(frames: int, rate: float, compress: bool, shm_pool_bytes: int,
        busy_wait: bool = False) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    pool = [synthetic_frame(i) for i in range(8)]
    stamp_ns, put_start_ns, put_end_ns = (np.zeros(frames, np.int64) for _ in range(3))
    with ZenohBus(BusSettings(listen=(endpoint,)), shm_pool_bytes=shm_pool_bytes) as bus, \
            bus.publisher(bus.keys.frames, compress=compress) as publisher:
        receiver = subprocess.Popen([sys.executable, "-m", "lab.bus.bench", "--receive", endpoint,
                                     "--frames", str(frames)], stdout=subprocess.PIPE, text=True)
        assert receiver.stdout is not None
        receiver.stdout.readline()
        if not publisher.wait_for_subscribers(10.0):
            raise RuntimeError("receiver never subscribed")
        period = 1.0 / rate
        start = time.monotonic()
        for seq in range(frames):
            _wait_until(start + seq * period, busy_wait)
            stamp_ns[seq] = time.monotonic_ns()
            frame = pool[seq % len(pool)].model_copy(update={"seq": seq, "stamp_ns": int(stamp_ns[seq])})
            put_start_ns[seq] = time.monotonic_ns()
            publisher.put(frame)
            put_end_ns[seq] = time.monotonic_ns()
        output, _ = receiver.communicate(timeout=30)
    encode_ms = _encode_times(pool, min(frames, ENCODE_PASS_FRAMES), rate, compress)
    rows = np.array(json.loads(output.strip().splitlines()[-1]), dtype=np.int64).reshape(-1, 4)
    seqs, arrived, decode_start, decoded = rows.T
    put_start = put_start_ns[seqs]
    latencies = (decoded - put_start) / 1e6
    from_stamp = (decoded - stamp_ns[seqs]) / 1e6
    stages = {"encode": encode_ms, "put": (put_end_ns[seqs] - put_start) / 1e6, "arrive": (arrived - put_start) / 1e6,
              "wake": (decode_start - arrived) / 1e6, "decode": (decoded - decode_start) / 1e6}
    return {"received": len(latencies), "median_ms": float(np.median(latencies)),
            "p99_ms": float(np.percentile(latencies, 99)), "max_ms": float(latencies.max()),
            "from_stamp_ms": (float(np.median(from_stamp)), float(np.percentile(from_stamp, 99))),
            "bytes": len(encode(pool[0], compress=compress)),
            "stages": {name: (float(np.median(v)), float(np.percentile(v, 99))) for name, v in stages.items()},
            "worst": [int(s) for s in seqs[np.argsort(latencies)[-3:][::-1]]]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.bus.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--shm-pool-mb", type=int, default=SHM_POOL_BYTES >> 20,
                        help="shared memory for large payloads on the sender; 0 = Zenoh's implicit SHM only")
    parser.add_argument("--busy-wait", action="store_true",
                        help="the sender spins until each frame is due instead of sleeping (warm caches)")
    parser.add_argument("--receive", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # as every service does (shared.runtime)
    if args.receive:
        receive(args.receive, args.frames)
        return 0
    results = {}
    print("| transport | frames received | bytes/frame | median ms | p99 ms | max ms | from stamp median / p99 ms "
          "| slowest frames |")
    print("|---|---|---|---|---|---|---|---|")
    for compress in (False, True):
        r = results[compress] = run(args.frames, args.rate, compress, args.shm_pool_mb << 20, args.busy_wait)
        name = "compressed (JPEG + zstd)" if compress else "raw"
        print(f"| {name} | {r['received']}/{args.frames} | {r['bytes']:,} | {r['median_ms']:.2f} "
              f"| {r['p99_ms']:.2f} | {r['max_ms']:.2f} | {r['from_stamp_ms'][0]:.2f} / {r['from_stamp_ms'][1]:.2f} "
              f"| {', '.join(map(str, r['worst']))} |", flush=True)
    print("\n| transport | " + " | ".join(f"{s} median/p99 ms" for s in STAGES) + " |")
    print("|---|" + "---|" * len(STAGES))
    for compress, r in results.items():
        cells = " | ".join(f"{r['stages'][s][0]:.2f} / {r['stages'][s][1]:.2f}" for s in STAGES)
        print(f"| {'compressed' if compress else 'raw'} | {cells} |")
    print(f"\n| raw frame | back to back ms | after a {1e3 / args.rate:.0f} ms sleep ms |")
    print("|---|---|---|")
    for name, (warm, cold) in wake_cost(args.rate).items():
        print(f"| {name} | {warm:.3f} | {cold:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
