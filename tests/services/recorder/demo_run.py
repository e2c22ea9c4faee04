"""A demo-style recording made the way ``./run demo`` makes one, on the in-memory bus.

A scenario is rendered, replayed in lockstep into the real tracker service (ECO-HC, started from
the ground truth), and the recorder service writes everything on the bus (frames, truth, poses,
tracks, the tracker's health) in the Foxglove layout. ``replay_through_tracker`` plays a file
into a fresh tracker and returns the tracks it published.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from services.recorder.service import RecorderSettings, run_recorder
from services.replay.service import ReplaySettings, run_replay
from services.sim.render_file import render_to_mcap
from services.sim.simulation import SimSettings
from services.tracker.adapter_settings import AdapterSettings
from services.tracker.eco import EcoSettings, EcoTracker
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import run
from shared.membus import MemoryBus
from shared.recording.mcapfile import WriterSettings
from shared.runtime import Counters, ServiceRuntime
from shared.schemas import TargetTrack
from shared.settings import BusSettings

SCENARIO = "short_disappearance"


@contextmanager
def tracker_on(bus: MemoryBus) -> Iterator[None]:
    following = Following(FollowingSettings(), lambda: EcoTracker(EcoSettings()))
    rt = ServiceRuntime("tracker", BusSettings(), bus=bus, handle_signals=False, health_period=0.5)
    started = threading.Event()

    def serve() -> None:
        with rt:
            started.set()
            run(rt, following, AdapterSettings(init_from_groundtruth=True))

    thread = threading.Thread(target=serve, name="tracker", daemon=True)
    thread.start()
    assert started.wait(30)
    try:
        yield
    finally:
        rt.stopping.set()
        thread.join(30)


@contextmanager
def recorder_on(bus: MemoryBus, writers: list[WriterSettings]) -> Iterator[None]:
    stopping = threading.Event()
    threads = [threading.Thread(target=run_recorder, args=(bus, RecorderSettings(writer=w), stopping, Counters()),
                                daemon=True) for w in writers]
    for thread in threads:
        thread.start()
    # every recorder subscribed before the first frame (a loaded machine took over 0.3 s: the
    # first track went unrecorded)
    assert bus.wait_for_match(bus.keys.tracks.key, timeout=30.0, count=len(writers))
    try:
        yield
    finally:
        stopping.set()
        for thread in threads:
            thread.join(30)


def make_demo_recordings(folder: Path, seconds: float, writers: list[WriterSettings]) -> None:
    rendered = folder / "rendered.mcap"
    render_to_mcap(SCENARIO, 1, rendered, SimSettings(), MemoryBus().keys, duration_s=seconds, codec="raw")
    bus = MemoryBus()
    with tracker_on(bus), recorder_on(bus, writers):
        code = run_replay(bus, ReplaySettings(files=(rendered,), lockstep=True, lockstep_timeout_s=10),
                          threading.Event(), Counters())
        assert code == 0
        threading.Event().wait(0.3)
    bus.close()


def replay_through_tracker(path: Path) -> list[TargetTrack]:
    bus = MemoryBus()
    tracks: list[TargetTrack] = []
    with tracker_on(bus), bus.subscribe(bus.keys.tracks, tracks.append):
        code = run_replay(bus, ReplaySettings(files=(path,), lockstep=True, lockstep_timeout_s=10),
                          threading.Event(), Counters())
        assert code == 0
    bus.close()
    return tracks
