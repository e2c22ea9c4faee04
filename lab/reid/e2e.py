"""End to end over Zenoh: simulator recording -> tracker + re-id processes -> was the person got back?

    python -m lab.reid.e2e [--scenario long_disappearance] [--seed 1] [--log-dir DIR]

Renders the scenario open-loop with ``services.sim`` into memory (deterministic for a seed),
starts the real ``services.tracker`` and ``services.reid`` processes (fresh gallery: re-id
enrols the person during the scenario's opening pause and initialises the tracker), publishes
the frames over Zenoh in real time and records what comes back. Reports:

* when PL first reaches 2 after the person left,
* when the face is visible again (first frame after that where YuNet finds a face of at least
  ``min_face_px`` inside the true target box, computed offline on the same frames),
* when re-id's answer arrived — ``Reacquired``, or a correcting ``TargetInit`` when the tracker
  had left PL = 2 by itself onto something else — in camera time and wall clock relative to
  that frame's publication, its box's IoU with the true target box, and whether the tracker
  re-initialised on the person (the first track of the new ``track_id`` overlaps the truth).

Exit code 0 when the answer came within 1 s and both boxes overlap the truth (IoU > 0.3; the
truth box covers the whole person, an upper-body box reaches about 0.5).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from services.reid.faces import FaceModels
from services.reid.models import locate_models
from services.reid.settings import ReidSettings
from shared.bus import ZenohBus
from shared.schemas import Box, GroundTruth, Reacquired, RGBDFrame, TargetInit, TargetTrack
from shared.settings import BusSettings

log = logging.getLogger("humanfollow.reid.e2e")
ROOT = Path(__file__).resolve().parents[2]


def render(scenario: str, seed: int) -> tuple[list[RGBDFrame], list[GroundTruth], float]:
    from services.sim.scenarios import get_scenario
    from services.sim.simulation import SimSettings, Simulation

    settings = SimSettings()
    sim = Simulation(get_scenario(scenario), seed=seed, settings=settings)
    frames, truths = [], []
    for step in sim.run():
        frames.append(step.frame)
        truths.append(step.truth)
    return frames, truths, settings.fps


def face_visible_again(frames: list[RGBDFrame], truths: list[GroundTruth], after: int,
                       min_face_px: float) -> int | None:
    """First frame index > ``after`` with a detected face inside the true target box."""
    models = FaceModels(locate_models())
    for index in range(after + 1, len(frames)):
        box = truths[index].target_box
        if box is None:
            continue
        for face in models.detect(frames[index].rgb):
            cx, cy = face.center
            if face.box[2] >= min_face_px and box.x <= cx <= box.x + box.w and box.y <= cy <= box.y + box.h:
                return index
    return None


@dataclass
class Inbox:
    """Messages with their arrival time (monotonic)."""

    tracks: list[tuple[float, TargetTrack]] = field(default_factory=list)
    reacquired: list[tuple[float, Reacquired]] = field(default_factory=list)
    inits: list[tuple[float, TargetInit]] = field(default_factory=list)
    alive: set[str] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, name: str, message: object) -> None:
        with self.lock:
            getattr(self, name).append((time.monotonic(), message))


def start(module: str, args: list[str], log_file: Path) -> subprocess.Popen:
    handle = log_file.open("w")
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, stdout=handle,
                            stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def run(args: argparse.Namespace) -> int:
    frames, truths, fps = render(args.scenario, args.seed)
    log.info("rendered %d frames of %s at %g fps", len(frames), args.scenario, fps)
    log_dir = Path(args.log_dir or tempfile.mkdtemp(prefix="reid-e2e-"))
    log_dir.mkdir(parents=True, exist_ok=True)
    endpoint = f"tcp/127.0.0.1:{args.port}"
    inbox = Inbox()
    published: dict[int, float] = {}
    with ZenohBus(BusSettings(listen=(endpoint,))) as bus:
        keys = bus.keys
        with bus.publisher(keys.frames) as camera, \
                bus.subscribe(keys.tracks, lambda m: inbox.add("tracks", m)), \
                bus.subscribe(keys.reacquired, lambda m: inbox.add("reacquired", m)), \
                bus.subscribe(keys.target_init, lambda m: inbox.add("inits", m)), \
                bus.watch_alive(lambda name, up: inbox.alive.add(name) if up else None):
            procs = [start("services.tracker", ["--connect", endpoint], log_dir / "tracker.log"),
                     start("services.reid", ["--connect", endpoint, "--gallery",
                                             str(log_dir / "gallery.npz"), *args.reid_arg],
                           log_dir / "reid.log")]
            try:
                deadline = time.monotonic() + 60.0
                while not {"tracker", "reid"} <= inbox.alive and time.monotonic() < deadline:
                    time.sleep(0.1)
                if not {"tracker", "reid"} <= inbox.alive:
                    log.error("services did not come up (alive: %s); logs in %s", inbox.alive, log_dir)
                    return 1
                time.sleep(2.0)  # subscriptions settle
                begin = time.monotonic()
                for index, frame in enumerate(frames):
                    wait = begin + index / (fps * args.speed) - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                    camera.put(frame)
                    published[frame.seq] = time.monotonic()
                time.sleep(1.0)
            finally:
                for process in procs:
                    stop(process)
    return report(frames, truths, inbox, published, log_dir, fps)


def _iou(a: Box, b: Box | None) -> float:
    return 0.0 if b is None else a.iou(b)


def report(frames: list[RGBDFrame], truths: list[GroundTruth], inbox: Inbox, published: dict[int, float], log_dir: Path,
           fps: float) -> int:
    truth_of = {t.frame_seq: t for t in truths}
    tracks = inbox.tracks
    print(f"logs: {log_dir}")
    print(f"frames published {len(published)}, tracks received {len(tracks)}, "
          f"inits {len(inbox.inits)}, reacquired {len(inbox.reacquired)}")
    for _arrival, init in inbox.inits:
        print(f"TargetInit ({init.source}) for frame {init.frame_seq}: box IoU with truth "
              f"{_iou(init.box, truth_of[init.frame_seq].target_box):.2f}")
    previous = None
    for _, track in tracks:
        if track.pl != previous:
            truth = truth_of[track.frame_seq].target_box
            print(f"  frame {track.frame_seq}: PL {previous} -> {track.pl} (track {track.track_id}, "
                  f"IoU with truth {_iou(track.box, truth):.2f}, target in view: {truth is not None})")
            previous = track.pl
    gone = next((t.frame_seq for t in truths if t.target_box is None), None)
    pl2 = next((m for _, m in tracks if m.pl == 2 and gone is not None and m.frame_seq >= gone - 60), None)
    print(f"target leaves the image at frame {gone}; PL = 2 first at frame "
          f"{None if pl2 is None else pl2.frame_seq}")
    if pl2 is None:
        return 1
    visible = face_visible_again(frames, truths, pl2.frame_seq, ReidSettings().min_face_px)
    print(f"face visible again at frame {visible}")
    # Reacquired while PL = 2, or a TargetInit correcting a wrong self-recovery of the tracker
    after = sorted([(t, m) for t, m in inbox.reacquired if m.frame_seq > pl2.frame_seq]
                   + [(t, m) for t, m in inbox.inits if m.frame_seq > pl2.frame_seq],
                   key=lambda pair: pair[0])
    if visible is None or not after:
        print("neither Reacquired nor a correcting TargetInit after PL = 2")
        return 1
    arrival, found = after[0]
    kind = "Reacquired" if isinstance(found, Reacquired) else "TargetInit (correction)"
    wall_latency = arrival - published[visible]
    newest = max(seq for seq, stamp in published.items() if stamp <= arrival)
    latency = (newest - visible) / fps  # camera time: the same as wall time at --speed 1
    right = _iou(found.box, truth_of[found.frame_seq].target_box)
    similarity = f"similarity {found.similarity:.2f}" if isinstance(found, Reacquired) else "reid"
    print(f"{kind} for frame {found.frame_seq} ({similarity}) arrived "
          f"{latency:.2f} s of camera time ({wall_latency:.2f} s wall) after the face-visible "
          f"frame was published; box IoU with truth {right:.2f}")
    old_id = pl2.track_id
    new = [m for _, m in tracks if m.track_id != old_id and m.frame_seq >= found.frame_seq]
    if not new:
        print("the tracker did not re-initialise")
        return 1
    first = new[0]
    overlaps = [_iou(m.box, truth_of[m.frame_seq].target_box) for m in new]
    print(f"tracker re-initialised (track_id {old_id} -> {first.track_id}) at frame "
          f"{first.frame_seq}: IoU with truth first {overlaps[0]:.2f}, mean over the "
          f"{len(new)} following tracks {sum(overlaps) / len(overlaps):.2f}, final PL {new[-1].pl}")
    ok = latency <= 1.0 and right > 0.3 and overlaps[0] > 0.3
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.reid.e2e", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="long_disappearance")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--port", type=int, default=7491)
    parser.add_argument("--log-dir", type=Path)
    parser.add_argument("--speed", type=float, default=1.0,
                        help="publishing speed relative to real time (frame stamps stay sim time)")
    parser.add_argument("--reid-arg", action="append", default=[],
                        help="extra argument for the reid process (repeatable)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s e2e %(levelname)s %(message)s")
    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
