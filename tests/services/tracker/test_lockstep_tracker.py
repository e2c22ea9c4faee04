"""The tracker with ``--lockstep``: a frame the source held back for a slow step is no stale frame."""

from __future__ import annotations

from services.tracker.adapter_settings import AdapterSettings
from services.tracker.eco import EcoSettings, EcoTracker
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import TrackerService
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import RGBDFrame, TargetTrack
from shared.settings import BusSettings
from tests.services.tracker.synthetic import scene, target_box
from tests.services.tracker.test_bad_input_tracker import EPOCH_NS, FRAME_NS, INTRINSICS


def _tracked(lockstep: bool, host_gaps_s: list[float]) -> tuple[list[int], dict[str, int]]:
    """Frames 0..N at 30 fps of capture time, each read ``host_gaps_s[k]`` s of host time after the one
    before (a lockstep source waits for a slow tracker meanwhile); the frames tracked, the refusals."""
    bus = MemoryBus()
    following = Following(FollowingSettings(), lambda: EcoTracker(EcoSettings()))
    now = [100.0]
    tracks: list[TargetTrack] = []
    with ServiceRuntime("tracker", BusSettings(), bus=bus, handle_signals=False, health_period=60.0) as rt, \
            TrackerService(rt, following, AdapterSettings(init_box=target_box(0), lockstep=lockstep),
                           clock=lambda: now[0]) as service, \
            bus.subscribe(bus.keys.tracks, tracks.append):
        frames = bus.publisher(bus.keys.frames)
        for seq, gap in enumerate(host_gaps_s):
            now[0] += gap
            frames.put(RGBDFrame(stamp_ns=EPOCH_NS + seq * FRAME_NS, seq=seq, intrinsics=INTRINSICS,
                                 rgb=scene(seq)))
            service.poll(timeout=0.0)
        return [t.frame_seq for t in tracks], dict(rt.counters.rejected_kinds)


GAPS = [0.03] * 6 + [1.5, 0.03, 2.5] + [0.03] * 5   # two long steps of a loaded machine


def test_in_lockstep_every_frame_is_tracked_however_long_the_host_took() -> None:
    tracked, refused = _tracked(True, GAPS)
    assert tracked == list(range(len(GAPS))) and refused == {}


def test_live_the_same_gaps_make_frames_stale() -> None:
    tracked, refused = _tracked(False, GAPS)
    assert refused.get("frame-stale", 0) >= 1 and len(tracked) < len(GAPS)
