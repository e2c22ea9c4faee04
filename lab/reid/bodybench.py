"""Re-id CPU with the body re-identifier: idle at PL 0 (with the body refresh) and searching at PL 2.

    python -m lab.reid.bodybench [--scenario back_turned_return] [--duration 10] [--fps 30] [--embedding-dir DIR]

Frames are the simulator's (open loop, with depth) while the target walks away from the robot,
her back to it; the gallery is her face from the scenario's opening seconds and her body from
the same frames, as enrolment makes them. The real adapter (``ReidService``) runs over an
in-process ``MemoryBus`` at ``--fps`` camera frames per second in real time, with one track per
frame: PL = 0 and learning on the true target box (idle; the body's look is refreshed once a
second), or PL = 2 (searching: faces and bodies; the consecutive counts are set out of reach, so
the search runs for the whole measurement instead of pausing after a reacquisition). CPU is the
process CPU time minus the time spent publishing the camera's and tracker's messages, divided by
wall time; the search rate counts the body decisions made per wall second, and CPU a search is
the searching run's CPU over its searches (frame decoding included), which the load changes much
less than the rate: 1000 / it bounds the rate one free core sustains. ``--embedding-dir``
adds the learned body embedding (every candidate of every search and every refreshed look is
embedded). Each run also prints the CPU of the face detection and embedding calls (process CPU
time during the calls, OpenCV's threads included) and how many ran; ``--identity-whole-frame``
runs the identity check at PL 0 on the whole frame, as it did before it looked only in the
tracked box's head band.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from services.reid.body import describe
from services.reid.bodyembed import BodyEmbedder, body_embedder
from services.reid.core import ReidCore
from services.reid.faces import Face, FaceModels
from services.reid.gallery import Gallery
from services.reid.models import locate_models
from services.reid.people import find_people
from services.reid.service import ReidService
from services.reid.settings import ReidSettings
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, GroundTruth, PersonLost, RGBDFrame, TargetTrack
from shared.settings import BusSettings


def render(scenario: str, start_s: float, seconds: float) -> list[tuple[RGBDFrame, GroundTruth]]:
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import SimSettings, Simulation

    sim = Simulation(get_scenario(scenario), 1, SimSettings())
    return [(s.frame, s.truth) for s in sim.run(int((start_s + seconds) * 30)) if s.time_s >= start_s
            or s.time_s < 2.0]


def enrolled(models: FaceModels, frames: list[tuple[RGBDFrame, GroundTruth]], settings: ReidSettings) -> Gallery:
    embeddings, looks = [], []
    for frame, _ in frames[:60:6]:
        faces = models.detect(frame.rgb)
        if faces:
            embeddings.append(models.embed(frame.rgb, max(faces, key=lambda f: f.area)))
        depth = frame.depth.astype(np.float32) * np.float32(frame.intrinsics.depth_scale)  # type: ignore[union-attr]
        depth[depth == 0] = np.nan
        segments = find_people(depth, frame.rgb, frame.intrinsics, settings.mount, settings.body.people)
        looks += [describe(s, settings.body.look).vector() for s in segments[:1]]
    return Gallery("bench", np.stack(embeddings), models.files.recognizer_sha256,
                   body_looks=np.stack(looks), body_anchors=len(looks))


class TimedFaces:
    """The face models with the process CPU time (OpenCV's worker threads included) their calls take."""

    def __init__(self, models: FaceModels) -> None:
        self.models = models
        self.recognizer_sha256 = models.recognizer_sha256
        self.cpu_s = {"detect": 0.0, "embed": 0.0}
        self.calls = {"detect": 0, "embed": 0}

    def warm_up(self) -> None:
        self.models.warm_up()

    def _count(self, kind: str, start: float) -> None:
        self.cpu_s[kind] += time.process_time() - start
        self.calls[kind] += 1

    def detect(self, rgb: np.ndarray) -> list[Face]:
        start = time.process_time()
        try:
            return self.models.detect(rgb)
        finally:
            self._count("detect", start)

    def embed(self, rgb: np.ndarray, face: Face) -> np.ndarray:
        start = time.process_time()
        try:
            return self.models.embed(rgb, face)
        finally:
            self._count("embed", start)


def service_cpu(models: FaceModels, gallery: Gallery, frames: list[tuple[RGBDFrame, GroundTruth]], pl: PersonLost,
                duration: float, fps: float, settings: ReidSettings,
                embedder: BodyEmbedder | None = None) -> dict[str, float]:
    timed = TimedFaces(models)
    core = ReidCore(settings, timed, gallery, embedder)
    bus = MemoryBus()
    publishing, searches = 0.0, 0
    with ServiceRuntime("reid", BusSettings(), bus=bus, handle_signals=False) as rt, \
            ReidService(rt, core, settings) as service, \
            bus.publisher(bus.keys.frames) as camera, bus.publisher(bus.keys.tracks) as tracker:
        start, cpu_start = time.monotonic(), time.process_time()
        seq = 0
        while time.monotonic() - start < duration:
            seq += 1
            frame, truth = frames[seq % len(frames)]
            box = truth.target_box or Box(x=0, y=0, w=9, h=9)
            publish_start = time.thread_time()
            stamp = time.time_ns()
            tracker.put(TargetTrack(stamp_ns=stamp, seq=seq, frame_seq=seq, track_id=1, box=box, center=box.center,
                                    depth_m=truth.target_distance_m or -1.0, psr=9.0, psr_aver=9.0, pl=pl,
                                    learned=pl == 0, latency_ms=1.0))
            camera.put(frame.model_copy(update={"seq": seq, "stamp_ns": stamp}))
            publishing += time.thread_time() - publish_start
            result = service.poll(timeout=0.0)
            searches += int(result is not None and result.body_decision is not None)
            wait = start + seq / fps - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        wall = time.monotonic() - start
        busy = time.process_time() - cpu_start - publishing
    return {"cpu": busy / wall, "frames": float(seq), "searches_per_s": searches / wall,
            "cpu_ms_per_search": 1e3 * busy / searches if searches else float("nan"),
            "looks": float(len(core.body.gallery)),
            **{f"{kind}_calls": float(n) for kind, n in timed.calls.items()},
            **{f"{kind}_cpu": cpu / wall for kind, cpu in timed.cpu_s.items()}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.reid.bodybench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="back_turned_return")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per service run")
    parser.add_argument("--fps", type=float, default=30.0, help="camera frame rate")
    parser.add_argument("--embedding-dir", type=Path, help="the learned body embedding's model folder")
    parser.add_argument("--identity-whole-frame", action="store_true",
                        help="the identity check detects faces in the whole frame (identity.whole_frame), "
                             "as before issue 18's cost work, instead of in the box's head band")
    args = parser.parse_args(argv)
    models = FaceModels(locate_models())
    base = ReidSettings()
    if args.identity_whole_frame:
        base = base.model_copy(update={"identity": base.identity.model_copy(update={"whole_frame": True})})
    embedder = body_embedder(args.embedding_dir, base.body.embedding_model, base.body.embedding_threads)
    frames = render(args.scenario, 4.0, 6.0)
    gallery = enrolled(models, frames, base)
    searching = base.model_copy(update={"consecutive_matches": 1_000_000, "body": base.body.model_copy(
        update={"match": base.body.match.model_copy(update={"consecutive": 1_000_000})})})
    runs: tuple[tuple[str, PersonLost, ReidSettings], ...] = (
        ("idle (PL=0, body refresh 1 Hz)", 0, base), ("searching (PL=2)", 2, searching))
    for label, pl, settings in runs:
        figures = service_cpu(models, gallery, frames[60:], pl, args.duration, args.fps, settings, embedder)
        print(f"service {label} at {args.fps:g} fps for {args.duration:g} s: "  # noqa: T201 - the bench's output
              f"CPU {100 * figures['cpu']:.1f} % of one core, {figures['searches_per_s']:.1f} body searches/s "
              f"({figures['cpu_ms_per_search']:.1f} ms CPU a search, frames included), "
              f"{figures['frames']:.0f} frames, gallery of {figures['looks']:.0f} body looks; of it face detection "
              f"{100 * figures['detect_cpu']:.1f} % ({figures['detect_calls']:.0f} runs), face embedding "
              f"{100 * figures['embed_cpu']:.1f} % ({figures['embed_calls']:.0f} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
