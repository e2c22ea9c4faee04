"""Re-id's CPU in its real process over a real router, fed a recorded run at the camera's full rate.

    python -m lab.reid.replaycpu RUN_FOLDER [RUN_FOLDER ...] [--fps 30] [--env HF_REID_SKIP_IDLE_FRAMES=false]

A run folder is what ``./run demo`` (or ``lab.reid.loopcpu``) leaves: ``recording.mcap`` and the
enrolled ``gallery.npz``. Starts a router and ``python -m services.reid --gallery <copy>`` (a
client, as the launcher starts it), then publishes the recording's camera frames (their bytes as
recorded) at ``--fps`` and, beside each, the tracker's recorded tracks of that frame restamped to
now (re-id refuses tracks older than ``track_stale_s``). So re-id gets 30 frames a second however
loaded the machine is, unlike the closed loop, where a starved simulator renders fewer (its
windows then read low). Re-id's ``utime + stime`` is read from ``/proc`` once a second; a window
counts as PL 0 when every track published in it says PL 0. Prints the median and p90 of the PL 0
windows (% of one core), the publisher's achieved rate, and the load average.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from lab.reid.loopcpu import cpu_ticks, p90, print_pl0
from shared.bus import ZenohBus
from shared.codec import peek_header
from shared.recording.mcapfile import RecordingReader
from shared.schemas import TargetTrack
from shared.settings import BusSettings, free_tcp_port

START_S = 4.0
"""Re-id's start-up (models, gallery) before the first frame is published."""


def load(recording: Path) -> tuple[list[tuple[int, bytes]], dict[int, list[TargetTrack]]]:
    """The camera frames (seq, payload) in recorded order and the tracks of each frame seq."""
    frames: list[tuple[int, bytes]] = []
    tracks: dict[int, list[TargetTrack]] = defaultdict(list)
    for item in RecordingReader(recording):
        if item.schema_name == "rgbd_frame":
            payload = item.payload
            frames.append((peek_header(payload).seq, payload))
        elif item.schema_name == "target_track":
            track = item.decode(TargetTrack)
            tracks[track.frame_seq].append(track)
    seqs = [seq for seq, _ in frames]
    if len(set(seqs)) != len(seqs) or seqs != sorted(seqs):
        frames = sorted(dict(frames).items())
    return frames, tracks


def wait_for_port(port: int, timeout_s: float = 30.0) -> None:
    """Until the router accepts connections (it starts slowly on a loaded machine)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def replay(folder: Path, fps: float, env: dict[str, str]) -> list[float]:
    frames, tracks = load(folder / "recording.mcap")
    workdir = Path(tempfile.mkdtemp(prefix="replaycpu-"))
    shutil.copy(folder / "gallery.npz", workdir / "gallery.npz")
    port = free_tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "deploy.router", "--listen", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    reid = None
    try:
        wait_for_port(port)
        reid = subprocess.Popen([sys.executable, "-m", "services.reid", "--gallery", str(workdir / "gallery.npz"),
                                 "--connect", endpoint], env={**os.environ, **env},
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with ZenohBus(BusSettings(connect=(endpoint,))) as bus:
            track_pub = bus.publisher(bus.keys.tracks, reliable=True)
            time.sleep(START_S)
            load_before = os.getloadavg()
            rows: list[tuple[frozenset[int], float]] = []
            window_pls: set[int] = set()
            hz = os.sysconf("SC_CLK_TCK")
            last_ticks, last_s = cpu_ticks(reid.pid), time.monotonic()
            start = due = time.monotonic()
            for seq, payload in frames:
                bus.put_raw(bus.keys.frames.key, payload, lossy=True)
                for track in tracks.get(seq, []):   # the tracker's answer, as soon as the frame is out
                    track_pub.put(track.model_copy(update={"stamp_ns": time.time_ns()}))
                    window_pls.add(track.pl)
                now = time.monotonic()
                if now - last_s >= 1.0:
                    ticks = cpu_ticks(reid.pid)
                    if ticks is None or last_ticks is None:
                        break   # re-id died
                    rows.append((frozenset(window_pls), 100.0 * (ticks - last_ticks) / hz / (now - last_s)))
                    last_ticks, last_s, window_pls = ticks, now, set()
                due += 1.0 / fps
                time.sleep(max(0.0, due - time.monotonic()))
            achieved = len(frames) / (time.monotonic() - start)
    finally:
        for process in (reid, router):
            if process is not None:
                process.terminate()
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
        shutil.rmtree(workdir, ignore_errors=True)
    at_pl0 = [cpu for pls, cpu in rows if pls == {0}]
    print(f"{folder}: {len(frames)} frames at {achieved:.1f} fps; load before {load_before[0]:.2f}, after "
          f"{os.getloadavg()[0]:.2f}")
    print("  per window (PLs, CPU %):", " ".join(f"{''.join(map(str, sorted(p))) or '-'}:{c:.1f}" for p, c in rows))
    if at_pl0:
        print_pl0(at_pl0)
    return at_pl0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+", help="run folders (recording.mcap, gallery.npz)")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--env", action="append", default=[], help="KEY=VALUE for re-id")
    args = parser.parse_args()
    env = dict(item.split("=", 1) for item in args.env)
    every: list[float] = []
    for folder in args.runs:
        every += replay(folder, args.fps, env)
    if every and len(args.runs) > 1:
        print(f"all PL 0 windows: {len(every)}, median {statistics.median(every):.1f} %, p90 {p90(every):.1f} %, "
              f"below 5 %: {sum(c < 5 for c in every)}")


if __name__ == "__main__":
    main()
