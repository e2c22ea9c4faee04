"""Camera per-frame cost: read + encode + publish, raw and compressed transport.

    python -m lab.camera.bench                       # synthetic 640x480 RGB-D (PTB layout)
    python -m lab.camera.bench --source otb:../shared/data/otb/Girl --frames 200

Without ``--source`` a PTB-layout folder of textured 640×480 colour PNGs and 16-bit depth PNGs
is written to a temporary directory. *read* is the source's iteration (file read + decode),
*encode* ``shared.codec.encode`` of the ``RGBDFrame``, *publish* the Zenoh put of the payload
to a subscriber in a second session over TCP on 127.0.0.1 (the subscriber only counts).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from services.camera.datasets import ptb_depth_from_mm
from services.camera.service import to_message
from services.camera.sources import open_source
from shared.bus import ZenohBus
from shared.codec import encode
from shared.settings import BusSettings


def write_synthetic_ptb(root: Path, frames: int, width: int, height: int) -> Path:
    """Natural-ish content (smooth gradients + noise + edges) so JPEG/zstd sizes are realistic."""
    rng = np.random.default_rng(0)
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    for n in range(1, frames + 1):
        shift = 4.0 * n
        base = np.stack([128 + 90 * np.sin((x + shift) / 37), 128 + 90 * np.cos(y / 23),
                         128 + 60 * np.sin((x + y + shift) / 51)], axis=-1)
        rgb = np.clip(base + rng.normal(0, 2, base.shape), 0, 255).astype(np.uint8)
        cv2.rectangle(rgb, (int(100 + shift) % width, 120), (int(220 + shift) % width, 400), (200, 40, 40), -1)
        depth = (1500 + 800 * np.sin(x / 90) + 5 * y + rng.normal(0, 8, x.shape)).clip(0, 65535).astype(np.uint16)
        depth[:, :20] = 0
        cv2.imwrite(str(root / "rgb" / f"r-{n}-{n}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(root / "depth" / f"d-{n}-{n}.png"), ptb_depth_from_mm(depth))
    k = [[width / 1.1547, 0, width / 2], [0, width / 1.1547, height / 2], [0, 0, 1]]
    (root / "frames.json").write_text(f'{{"K": {k}}}')
    return root


def _ms(samples: list[float]) -> str:
    return f"{statistics.median(samples) * 1e3:7.2f} {np.percentile(samples, 95) * 1e3:7.2f}"


def run(source_spec: str, frames: int, port: int) -> None:
    endpoint = f"tcp/127.0.0.1:{port}"
    received = [0]
    lock = threading.Lock()

    def count(_key: str, _payload: bytes, _kind: str | None) -> None:
        with lock:
            received[0] += 1

    with ZenohBus(BusSettings(listen=(endpoint,))) as subscriber_bus, \
            ZenohBus(BusSettings(connect=(endpoint,))) as bus:
        key = bus.keys.frames.key
        with subscriber_bus.subscribe_raw(key, count), bus.publisher(bus.keys.frames) as publisher:
            publisher.wait_for_subscribers(10.0)
            source = open_source(source_spec)
            read_s, loaded = [], []
            iterator = iter(source)
            for _ in range(frames):
                start = time.perf_counter()
                frame = next(iterator, None)
                if frame is None:
                    break
                read_s.append(time.perf_counter() - start)
                loaded.append(frame)
            source.close()
            print(f"source {source.name}: {len(loaded)} frames of {loaded[0].rgb.shape[1]}x{loaded[0].rgb.shape[0]}, "
                  f"depth {'yes' if loaded[0].depth is not None else 'no'}")
            print(f"{'transport':11s} {'stage':8s} {'median':>7s} {'p95':>7s}  (ms per frame)")
            print(f"{'':11s} {'read':8s} {_ms(read_s)}")
            for compress in (False, True):
                encode_s, publish_s, sizes = [], [], []
                for seq, frame in enumerate(loaded):
                    message = to_message(frame, seq, time.time_ns(), "camera")
                    start = time.perf_counter()
                    payload = encode(message, compress=compress)
                    encoded = time.perf_counter()
                    bus.put_raw(key, payload)
                    published = time.perf_counter()
                    encode_s.append(encoded - start)
                    publish_s.append(published - encoded)
                    sizes.append(len(payload))
                    time.sleep(0.01)  # let the subscriber drain: measure the put, not a full queue
                name = "compressed" if compress else "raw"
                total = [r + e + p for r, e, p in zip(read_s, encode_s, publish_s)]
                print(f"{name:11s} {'encode':8s} {_ms(encode_s)}")
                print(f"{name:11s} {'publish':8s} {_ms(publish_s)}")
                print(f"{name:11s} {'total':8s} {_ms(total)}   payload {statistics.median(sizes) / 1024:.0f} KiB")
            time.sleep(0.5)
            print(f"subscriber received {received[0]} of {2 * len(loaded)} payloads")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="camera-bench", description=__doc__.split("\n")[0])
    parser.add_argument("--source", help="any camera --source spec (default: synthetic PTB at --width x --height)")
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--port", type=int, default=17999, help="127.0.0.1 TCP port for the benchmark's Zenoh link")
    args = parser.parse_args(argv)
    if args.source:
        run(args.source, args.frames, args.port)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        root = write_synthetic_ptb(Path(tmp) / "synthetic", args.frames, args.width, args.height)
        run(f"ptb:{root}", args.frames, args.port)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
