"""Re-id timings: face detection + embedding per 640x480 frame, and service CPU idle/searching.

    python -m lab.reid.bench [--frames-dir tests/data/faces] [--iterations 60]
                                  [--duration 10] [--fps 30]

The service figures run the real adapter (``ReidService``) over an in-process ``MemoryBus`` at
``--fps`` camera frames per second in real time, with a tracker track per frame saying PL = 0
(idle) or PL = 2 (searching, the enrolled person in view; the consecutive-match count is set
out of reach so the search runs for the whole measurement instead of pausing after a
reacquisition). CPU is the
process CPU time (all threads: OpenCV's workers, the health thread) minus the time spent
publishing the camera's and tracker's messages (encoding, which the camera process would pay),
divided by wall time: the share of one core the service would use.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from services.reid.core import ReidCore
from services.reid.faces import FaceModels
from services.reid.gallery import Gallery
from services.reid.models import locate_models
from services.reid.service import ReidService
from services.reid.settings import ReidSettings
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, CameraIntrinsics, PersonLost, RGBDFrame, TargetTrack
from shared.settings import BusSettings

WIDTH, HEIGHT = 640, 480


def load_frames(folder: Path) -> list[np.ndarray]:
    """Every JPEG/PNG in ``folder`` as RGB, letterboxed onto a 640x480 canvas."""
    frames = []
    for path in sorted([*folder.glob("*.jpg"), *folder.glob("*.png")]):
        bgr = cv2.imread(str(path))
        if bgr is None:
            continue
        scale = min(WIDTH / bgr.shape[1], HEIGHT / bgr.shape[0])
        resized = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        canvas = np.zeros((HEIGHT, WIDTH, 3), np.uint8)
        y0, x0 = (HEIGHT - resized.shape[0]) // 2, (WIDTH - resized.shape[1]) // 2
        canvas[y0:y0 + resized.shape[0], x0:x0 + resized.shape[1]] = resized
        frames.append(cv2.cvtColor(canvas, cv2.COLOR_BGR2RGB))
    if not frames:
        raise SystemExit(f"no images in {folder}")
    return frames


def time_models(models: FaceModels, frames: list[np.ndarray], iterations: int) -> dict[str, float]:
    detect_ms, embed_ms, total_ms, cpu_ms = [], [], [], []
    for index in range(iterations):
        rgb = frames[index % len(frames)]
        cpu_start = time.process_time()
        start = time.perf_counter()
        faces = models.detect(rgb)
        middle = time.perf_counter()
        for face in faces:
            models.embed(rgb, face)
        end = time.perf_counter()
        cpu_ms.append((time.process_time() - cpu_start) * 1e3)
        detect_ms.append((middle - start) * 1e3)
        if faces:
            embed_ms.append((end - middle) * 1e3 / len(faces))
        total_ms.append((end - start) * 1e3)
    return {"detect_median_ms": statistics.median(detect_ms),
            "embed_median_ms_per_face": statistics.median(embed_ms) if embed_ms else float("nan"),
            "detect_embed_median_ms": statistics.median(total_ms),
            "detect_embed_p90_ms": float(np.percentile(total_ms, 90)),
            "detect_embed_cpu_median_ms": statistics.median(cpu_ms)}


def _frame(rgb: np.ndarray, seq: int) -> RGBDFrame:
    intrinsics = CameraIntrinsics(fx=525.0, fy=525.0, cx=WIDTH / 2, cy=HEIGHT / 2,
                                  width=WIDTH, height=HEIGHT)
    return RGBDFrame(stamp_ns=time.time_ns(), seq=seq, intrinsics=intrinsics, rgb=rgb)


def service_cpu(models: FaceModels, gallery: Gallery, frames: list[np.ndarray], pl: PersonLost,
                duration: float, fps: float, settings: ReidSettings) -> dict[str, float]:
    """Share of one core used by the service's loop turns at ``fps`` with the tracker at ``pl``."""
    core = ReidCore(settings, models, gallery)
    bus = MemoryBus()
    before = models.detections_run
    publishing = 0.0
    with ServiceRuntime("reid", BusSettings(), bus=bus, handle_signals=False) as rt, \
            ReidService(rt, core, settings) as service, \
            bus.publisher(bus.keys.frames) as camera, bus.publisher(bus.keys.tracks) as tracker:
        start, cpu_start = time.monotonic(), time.process_time()
        seq = 0
        while time.monotonic() - start < duration:
            seq += 1
            publish_start = time.thread_time()
            tracker.put(TargetTrack(
                stamp_ns=seq, seq=seq, frame_seq=seq, track_id=1, box=Box(x=0, y=0, w=9, h=9),
                center=(4.5, 4.5), depth_m=2.0, psr=9.0, psr_aver=9.0, pl=pl, learned=pl == 0,
                latency_ms=1.0))
            camera.put(_frame(frames[seq % len(frames)], seq))
            publishing += time.thread_time() - publish_start
            service.poll(timeout=0.0)
            wait = start + seq / fps - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        wall = time.monotonic() - start
        busy = time.process_time() - cpu_start - publishing
    return {"cpu_share_of_one_core": busy / wall, "frames": float(seq),
            "detections_per_s": (models.detections_run - before) / wall}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.reid.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames-dir", type=Path, default=Path("tests/data/faces"))
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per service run")
    parser.add_argument("--fps", type=float, default=30.0, help="camera frame rate")
    parser.add_argument("--threads", type=int, help="OpenCV threads (default: OpenCV's choice)")
    args = parser.parse_args(argv)
    if args.threads is not None:
        cv2.setNumThreads(args.threads)
    models = FaceModels(locate_models())
    frames = load_frames(args.frames_dir)
    for name, value in time_models(models, frames, args.iterations).items():
        print(f"{name}: {value:.2f}")
    # never 'reacquire' (which pauses the search for the tracker): measure continuous searching
    settings = ReidSettings(consecutive_matches=1_000_000)
    embeddings = []
    for rgb in frames[:4]:
        faces = models.detect(rgb)
        if faces:
            embeddings.append(models.embed(rgb, max(faces, key=lambda f: f.area)))
    gallery = Gallery("bench", np.stack(embeddings), models.files.recognizer_sha256)
    states: tuple[tuple[str, PersonLost], ...] = (("idle (PL=0)", 0), ("searching (PL=2)", 2))
    for label, pl in states:
        figures = service_cpu(models, gallery, frames, pl, args.duration, args.fps, settings)
        print(f"service {label} at {args.fps:g} fps for {args.duration:g} s: "
              f"CPU {100 * figures['cpu_share_of_one_core']:.1f} % of one core, "
              f"{figures['detections_per_s']:.1f} detections/s, {figures['frames']:.0f} frames")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
