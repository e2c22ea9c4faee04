"""The tracker service on a real recording, over a real Zenoh session.

The simulator renders ``short_disappearance`` (the target hides behind a pillar) into an MCAP
recording, the replay service plays it back in lockstep and the tracker, started from the
recorded ground truth, must account for every frame: a ``TargetTrack`` or a counted drop.
"""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest

from shared.bus import ZenohBus
from shared.codec import decode
from shared.recording.mcapfile import RecordingReader
from shared.schemas import Health, RGBDFrame, TargetTrack
from shared.settings import BusSettings
from tests.procs import ROOT, ServiceProcess

pytestmark = [pytest.mark.integration, pytest.mark.load_tolerant]

SECONDS = 9.0  # she hides behind the pillar after about 6 s


def recorded_frames(path: Path, frames_key: str) -> list[int]:
    reader = RecordingReader(path)
    return [decode(m.payload, RGBDFrame).seq for m in reader if m.key == frames_key]


def test_every_recorded_frame_gets_a_track_or_is_counted(tmp_path: Path, free_port: int) -> None:
    recording = tmp_path / "short.mcap"
    subprocess.run([sys.executable, "-m", "services.sim", "render", "short_disappearance",
                    "--duration", str(SECONDS), "--out", str(recording)],
                   cwd=ROOT, check=True, timeout=120, capture_output=True)
    endpoint = f"tcp/127.0.0.1:{free_port}"
    tracks: list[TargetTrack] = []
    healths: list[Health] = []
    lock = threading.Lock()
    with ServiceProcess("services.tracker", "--init-from-groundtruth", "--listen", endpoint) as tracker:
        tracker.wait_for(r"tracker: running", 30)
        with ZenohBus(BusSettings(connect=(endpoint,))) as bus, \
                bus.subscribe(bus.keys.tracks, lambda t: _keep(lock, tracks, t)), \
                bus.subscribe(bus.keys.health("tracker"), lambda h: _keep(lock, healths, h)):
            frames = recorded_frames(recording, bus.keys.frames.key)
            replay = subprocess.run(
                [sys.executable, "-m", "services.replay", str(recording), "--lockstep",
                 "--lockstep-timeout-s", "2", "--connect", endpoint],
                cwd=ROOT, timeout=240, capture_output=True, text=True)
            assert replay.returncode == 0, replay.stdout + replay.stderr
            tracker.wait_for(r"running", 5)
            last = frames[-1]

            def settled() -> bool:
                with lock:
                    done = tracks and tracks[-1].frame_seq == last and healths
                    return bool(done) and healths[-1].frames_out == len(tracks)

            deadline = 15.0
            while not settled() and deadline > 0:
                threading.Event().wait(0.1)
                deadline -= 0.1
        assert tracker.process.poll() is None, tracker.output()
    with lock:
        tracked = {t.frame_seq for t in tracks}
        health = healths[-1]
    assert settled(), f"tracks for {len(tracked)} of {len(frames)} frames; health {health}"
    untracked = [seq for seq in frames if seq not in tracked]
    # only the frames before the first ground-truth box can go without a track, and they are counted
    assert len(untracked) <= 2 and health.dropped >= len(untracked), (untracked, health)
    assert health.rejected == 0
    assert any(t.pl >= 1 for t in tracks), "the pillar never made the tracker doubt"


def _keep(lock: threading.Lock, store: list, message: object) -> None:
    with lock:
        store.append(message)
