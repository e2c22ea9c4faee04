"""After a slow initialisation the tracker answers with a fresh track, not the init frame's stale one.

A 30 fps camera on the memory bus and a scripted core whose initialisation takes ``init_s`` of the
service's (scripted) host clock, as ECO's training does under load (0.5-2.5 s); each track sent is
judged at once by motion's own admission (``MotionCore.admit``, limit ``stale_after_s`` 0.3 s).
Before the fix the init frame's track went out ``init_s`` old: motion took it as fresh (its first
track: the reference of its capture clock) and after a 2.5 s initialisation refused the next 90
tracks, 3 s, as stamped ahead; after a re-initialisation it refused the init frame's track as stale.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from services.motion.core import MotionCore, MotionSettings
from services.tracker.adapter_settings import AdapterSettings
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import TrackerService
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, CameraIntrinsics, RGBDFrame, TargetInit
from shared.settings import BusSettings
from tests.services.tracker.fakes import ScriptedTracker

FPS = 30.0
T0 = 100.0
STEP_S = 0.02   # one track() of the scripted core, host time
BOX = (40.0, 30.0, 20.0, 40.0)
INTRINSICS = CameraIntrinsics(fx=300.0, fy=300.0, cx=80.0, cy=60.0, width=160, height=120)
LIMIT_S = MotionSettings().controller.stale_after_s


@dataclass
class Sent:
    """A track as motion received it: the frame, its true age (host time since capture), motion's verdict."""

    frame_seq: int
    age_s: float
    refused: str | None


@dataclass
class Run:
    sent: list[Sent] = field(default_factory=list)
    dropped: int = 0
    newest: int = 0
    detail: str = ""

    def refused(self) -> list[Sent]:
        return [s for s in self.sent if s.refused is not None]


def run(init_s: float, *, frames: int = 200, lockstep: bool = False, source_waits: bool = False,
        reinit_at: int | None = None) -> Run:
    """Frames 0.. captured at 30 fps of host time and sent as they are captured, also while the
    tracker computes; ``source_waits``: each frame only after the track of the one before (a source
    in lockstep). ``reinit_at``: an operator init on that frame, mid-stream."""
    now, seq, unread = [T0], [0], [False]
    bus, motion, result = MemoryBus(), MotionCore(MotionSettings()), Run()
    camera = bus.publisher(bus.keys.frames)

    def capture(waiting: bool = False) -> None:
        """Send the frames captured by ``now`` (only the next one if the source waits)."""
        while seq[0] < frames and T0 + seq[0] / FPS <= now[0] and not (source_waits and waiting):
            if seq[0] == reinit_at:
                service.request_init(TargetInit(stamp_ns=0, seq=1, frame_seq=seq[0], box=Box(
                    x=BOX[0], y=BOX[1], w=BOX[2], h=BOX[3]), source="operator"))
            camera.put(RGBDFrame(stamp_ns=10**12 + round(seq[0] * 1e9 / FPS), seq=seq[0],
                                 intrinsics=INTRINSICS, rgb=np.zeros((120, 160, 3), np.uint8)))
            seq[0] += 1
            waiting = unread[0] = True

    class Slow(ScriptedTracker):
        def initialize(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
            super().initialize(image, box)
            now[0] += init_s
            capture(waiting=True)

        def track(self, image: np.ndarray, estimate_scale: bool = True):  # noqa: ANN201 - the fake's result
            now[0] += STEP_S
            capture(waiting=True)
            return super().track(image, estimate_scale)

    following = Following(FollowingSettings(), lambda: Slow([10.0]))
    settings = AdapterSettings(init_box=BOX, lockstep=lockstep)
    with ServiceRuntime("tracker", BusSettings(), bus=bus, handle_signals=False, health_period=60.0) as rt, \
            TrackerService(rt, following, settings, clock=lambda: now[0]) as service:
        def judge(track) -> None:  # noqa: ANN001 - a TargetTrack
            problem, _ = motion.admit(track, now[0])
            result.sent.append(Sent(track.frame_seq, now[0] - (T0 + track.frame_seq / FPS),
                                    None if problem is None else problem.kind))

        with bus.subscribe(bus.keys.tracks, judge):
            while seq[0] < frames:
                capture()
                unread[0] = False
                if service.poll(timeout=0.0) is None and not unread[0] or source_waits:
                    now[0] = max(now[0], T0 + seq[0] / FPS)   # the camera's next frame
            service.poll(timeout=0.0)   # the last frame sent
        result.dropped, result.newest, result.detail = rt.counters.dropped, seq[0] - 1, rt.health().detail
    return result


@pytest.mark.parametrize("init_s", [1.5, 2.5])
def test_live_after_a_slow_init_motion_gets_fresh_tracks_only(init_s: float) -> None:
    r = run(init_s)
    assert r.sent[0].frame_seq == round(init_s * FPS)   # the newest frame, not the init frame 0
    assert max(s.age_s for s in r.sent) <= LIMIT_S, [s for s in r.sent if s.age_s > LIMIT_S][:3]
    assert r.refused() == []       # before: 2.5 s -> 90 (frames 75-164, 3 s) refused as ahead
    assert len(r.sent) + r.dropped == r.newest + 1   # frame 0 counted dropped, with the frames overwritten
    assert f"the track of frame 0 not sent: {init_s + 0.0:.2f} s old" in r.detail


def test_live_a_slow_reinitialisation_sends_no_track_motion_must_refuse() -> None:
    r = run(1.5, reinit_at=60)
    assert r.refused() == []       # before: the init frame's track, 1.5 s old, refused as stale
    assert 60 not in [s.frame_seq for s in r.sent] and max(s.age_s for s in r.sent) <= LIMIT_S
    assert len(r.sent) + r.dropped == r.newest + 1


def test_a_quick_init_answers_its_own_frame() -> None:
    assert run(0.2).sent[0].frame_seq == 0


@pytest.mark.parametrize("lockstep", [True, False])
def test_a_source_that_waits_for_the_track_gets_the_init_frames_answer(lockstep: bool) -> None:
    """In lockstep every frame is answered (docs/sim.md#lockstep); live, a source that sent nothing
    newer meanwhile (a replay in lockstep) waits for this track, and it is the newest there is."""
    r = run(1.5, frames=20, lockstep=lockstep, source_waits=True)
    assert [s.frame_seq for s in r.sent] == list(range(20)) and r.dropped == 0
