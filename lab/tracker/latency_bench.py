"""Latency of the tracker service at 640x480 over a real Zenoh session.

    python -m lab.tracker.latency_bench [--frames 300] [--rate 15] [--otb SEQUENCE_DIR] [--no-depth]

Starts ``python -m services.tracker`` as a subprocess listening on a free TCP port of 127.0.0.1,
publishes RGB-D frames (a textured target walking over a textured background, or an OTB
sequence resized to 640x480) at ``--rate`` Hz and collects the TargetTracks. Reports the median
and p99 of

- ``latency_ms`` as the service measures it: frame handed to the service -> TargetTrack built
  (tracking, PSR, credibility, depth, learning);
- end to end: frame published -> TargetTrack received here (adds encoding, the TCP hops and
  decoding; both ends are on one machine, so one clock).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from shared.bus import ZenohBus
from shared.schemas import CameraIntrinsics, RGBDFrame, TargetTrack
from shared.settings import BusSettings, free_tcp_port

WIDTH, HEIGHT = 640, 480
ROOT = Path(__file__).resolve().parents[2]


def synthetic_frames(count: int) -> tuple[list[np.ndarray], list[np.ndarray], tuple[float, ...]]:
    """A 60x150 textured person walking 2 px a frame to and fro at 2 m before a 4 m background."""
    rng = np.random.default_rng(7)
    background = cv2.resize(rng.integers(40, 200, (HEIGHT // 16, WIDTH // 16, 3), dtype=np.uint8),
                            (WIDTH, HEIGHT), interpolation=cv2.INTER_NEAREST)
    person = cv2.resize(rng.integers(0, 256, (150 // 6, 60 // 6, 3), dtype=np.uint8), (60, 150),
                        interpolation=cv2.INTER_NEAREST)
    rgbs, depths = [], []
    for index in range(count):
        span = WIDTH - 260
        step = (2 * index) % (2 * span)
        x = 100 + (step if step < span else 2 * span - step)
        rgb = background.copy()
        rgb[160:310, x:x + 60] = person
        depth = np.full((HEIGHT, WIDTH), 4000, np.uint16)
        depth[160:310, x:x + 60] = 2000
        rgbs.append(rgb)
        depths.append(depth)
    return rgbs, depths, (100.0, 160.0, 60.0, 150.0)


def otb_frames(folder: Path, count: int) -> tuple[list[np.ndarray], list[np.ndarray], tuple[float, ...]]:
    """An OTB sequence resized to 640x480 (flat 2 m depth: the bench measures time, not depth)."""
    from lab.tracker.experiments import load_otb

    targets = sorted(folder.glob("groundtruth_rect*.txt"))
    target = 1 if targets and targets[0].name == "groundtruth_rect_1.txt" else None
    frames, truth = load_otb(folder, target)
    sy, sx = HEIGHT / frames[0].shape[0], WIDTH / frames[0].shape[1]
    rgbs = [cv2.resize(f, (WIDTH, HEIGHT)) for f in frames[:count]]
    depths = [np.full((HEIGHT, WIDTH), 2000, np.uint16)] * len(rgbs)
    x, y, w, h = truth[0]
    return rgbs, depths, (x * sx, y * sy, w * sx, h * sy)



def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.tracker.latency_bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=300, help="frames to publish")
    parser.add_argument("--rate", type=float, default=15.0, help="publishing rate, Hz")
    parser.add_argument("--otb", type=Path, help="an OTB sequence folder instead of the synthetic scene")
    parser.add_argument("--no-depth", action="store_true", help="publish RGB only")
    args = parser.parse_args(argv)

    rgbs, depths, box = otb_frames(args.otb, args.frames) if args.otb else synthetic_frames(args.frames)
    intrinsics = CameraIntrinsics(fx=525.0, fy=525.0, cx=WIDTH / 2, cy=HEIGHT / 2, width=WIDTH, height=HEIGHT)
    port, robot = free_tcp_port(), f"bench{os.getpid()}"
    service = subprocess.Popen(
        [sys.executable, "-m", "services.tracker", "--init-box", ",".join(f"{v:.1f}" for v in box),
         "--robot-id", robot, "--listen", f"tcp/127.0.0.1:{port}", "--log-level", "WARNING"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    received: list[tuple[TargetTrack, int]] = []
    lock = threading.Lock()

    def on_track(track: TargetTrack) -> None:
        now = time.time_ns()
        with lock:
            received.append((track, now))

    alive = threading.Event()

    def on_alive(name: str, up: bool) -> None:
        if up and name == "tracker":
            alive.set()

    try:
        time.sleep(0.5)
        with ZenohBus(BusSettings(robot_id=robot, connect=(f"tcp/127.0.0.1:{port}",))) as bus, \
                bus.watch_alive(on_alive), \
                bus.subscribe(bus.keys.tracks, on_track), bus.publisher(bus.keys.frames) as frames:
            if not alive.wait(60.0) or not frames.wait_for_subscribers(10.0):
                sys.stderr.write("the tracker service did not come up\n")
                return 1
            period = 1.0 / args.rate
            next_at = time.perf_counter()
            for index, (rgb, depth) in enumerate(zip(rgbs, depths)):
                frames.put(RGBDFrame(stamp_ns=time.time_ns(), seq=index, intrinsics=intrinsics, rgb=rgb,
                                     depth=None if args.no_depth else depth))
                next_at += period
                time.sleep(max(0.0, next_at - time.perf_counter()))
            time.sleep(1.0)
    finally:
        service.send_signal(signal.SIGTERM)
        service.wait(timeout=20)

    with lock:
        tracks = list(received)
    if len(tracks) < 2:
        sys.stderr.write(f"only {len(tracks)} tracks received\n")
        return 1
    service_ms = np.array([t.latency_ms for t, _ in tracks[1:]])  # the first is the init frame
    e2e_ms = np.array([(now - t.stamp_ns) / 1e6 for t, now in tracks[1:]])
    source = args.otb.name if args.otb else "synthetic"
    sys.stdout.write(
        f"{source} {WIDTH}x{HEIGHT} {'RGB' if args.no_depth else 'RGB-D'}, {len(rgbs)} frames at "
        f"{args.rate:g} Hz: {len(tracks)} tracks ({len(rgbs) - len(tracks)} dropped)\n"
        f"service receive->publish: median {np.median(service_ms):.1f} ms, p99 {np.percentile(service_ms, 99):.1f} ms, "
        f"max {service_ms.max():.1f} ms\n"
        f"end to end publish->received: median {np.median(e2e_ms):.1f} ms, p99 {np.percentile(e2e_ms, 99):.1f} ms\n"
        f"learned on {sum(t.learned for t, _ in tracks)} frames; PL != 0 on {sum(t.pl != 0 for t, _ in tracks)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
