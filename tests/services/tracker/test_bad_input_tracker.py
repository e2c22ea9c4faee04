"""Bad input on every key the tracker reads, with the real ECO-HC tracker on the memory bus.

Frames: garbage, truncations, tiny 64x48 frames (a burst, and interleaved with the camera's),
a size change, absurd intrinsics, a frame 12 s old. Inits (``reid/init``, the ``tracker/init``
queryable, ``reid/reacquired``): garbage, truncations, NaN/inf, and schema-valid boxes that are
tiny (0.001 px), huge (1e308), off the image or mostly off it. The service must keep tracking the
same person on the next good frames, change its target for none of them, and count every
refusal in Health, by kind.
"""

from __future__ import annotations

import numpy as np
import pytest

from services.tracker.adapter_settings import AdapterSettings
from services.tracker.eco import EcoSettings, EcoTracker
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import TrackerService
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, CameraIntrinsics, Reacquired, RGBDFrame, TargetInit, TargetTrack
from shared.settings import BusSettings
from tests.services.bad_input import undecodable
from tests.services.tracker.synthetic import HEIGHT, WIDTH, scene, target_box

INTRINSICS = CameraIntrinsics(fx=300.0, fy=300.0, cx=WIDTH / 2, cy=HEIGHT / 2, width=WIDTH, height=HEIGHT)
FRAME_NS = 33_333_333
EPOCH_NS = 10**12


class Rig:
    def __init__(self) -> None:
        self.bus = MemoryBus()
        following = Following(FollowingSettings(), lambda: EcoTracker(EcoSettings()))
        self.rt = ServiceRuntime("tracker", BusSettings(), bus=self.bus, handle_signals=False, health_period=60.0)
        self.rt.__enter__()
        self.now = 100.0   # the service's host clock: one camera period per frame, whatever the machine's load
        self.service = TrackerService(self.rt, following, AdapterSettings(init_box=target_box(0)),
                                      clock=lambda: self.now).__enter__()
        self.tracks: list[TargetTrack] = []
        self._sub = self.bus.subscribe(self.bus.keys.tracks, self.tracks.append)
        self.frames = self.bus.publisher(self.bus.keys.frames)
        self.seq = 0
        self.scene_index = 0

    def good(self, n: int = 1, moving: bool = True) -> None:
        for _ in range(n):
            self.put(RGBDFrame(stamp_ns=EPOCH_NS + self.seq * FRAME_NS, seq=self.seq, intrinsics=INTRINSICS,
                               rgb=scene(self.scene_index)))
            self.scene_index += moving

    def put(self, frame: RGBDFrame) -> None:
        self.frames.put(frame)
        self.seq += 1
        self.now += FRAME_NS / 1e9
        self.service.poll(timeout=0.0)

    def raw(self, key: str, payload: bytes) -> None:
        self.bus.put_raw(key, payload)
        self.service.poll(timeout=0.0)

    def close(self) -> None:
        self._sub.close()
        self.service.__exit__(None, None, None)
        self.rt.__exit__(None, None, None)


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def tiny_frame(seq: int) -> RGBDFrame:
    small = CameraIntrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width=64, height=48)
    return RGBDFrame(stamp_ns=EPOCH_NS + seq * FRAME_NS, seq=seq, intrinsics=small, rgb=np.zeros((48, 64, 3), np.uint8))


def test_bad_frames_are_refused_and_counted_and_the_person_is_kept(rig: Rig) -> None:
    scene_of: dict[int, int] = {}

    def good(n: int = 1) -> None:
        for _ in range(n):
            scene_of[rig.seq] = rig.scene_index
            rig.good()

    good(10)
    sample = RGBDFrame(stamp_ns=EPOCH_NS + rig.seq * FRAME_NS, seq=rig.seq, intrinsics=INTRINSICS, rgb=scene(0))
    bad_payloads = undecodable(sample)
    for payload in bad_payloads:
        rig.raw(rig.bus.keys.frames.key, payload)
    good(2)
    for _ in range(60):                       # 2 s of 64x48 frames instead of the camera's
        rig.put(tiny_frame(rig.seq))
    for _ in range(30):                       # then interleaved with the camera's
        good()
        rig.put(tiny_frame(rig.seq))
    big = CameraIntrinsics(fx=600.0, fy=600.0, cx=320.0, cy=240.0, width=640, height=480)
    rig.put(RGBDFrame(stamp_ns=EPOCH_NS + rig.seq * FRAME_NS, seq=rig.seq, intrinsics=big,
                      rgb=np.zeros((480, 640, 3), np.uint8)))
    absurd = INTRINSICS.model_copy(update={"fx": 1e308})
    rig.put(RGBDFrame(stamp_ns=EPOCH_NS + rig.seq * FRAME_NS, seq=rig.seq, intrinsics=absurd,
                      rgb=scene(rig.scene_index)))
    rig.put(RGBDFrame(stamp_ns=EPOCH_NS + (rig.seq - 360) * FRAME_NS, seq=rig.seq, intrinsics=INTRINSICS,
                      rgb=scene(rig.scene_index)))       # captured 12 s ago
    good(10)

    c = rig.rt.counters
    assert c.rejected_kinds == {"frame-too-small": 90, "frame-geometry-changed": 1,
                                "frame-intrinsics-implausible": 1, "frame-stale": 1}
    assert rig.bus.rejected == len(bad_payloads)
    health = rig.rt.health()
    assert health.rejected == 93 + len(bad_payloads)
    assert "frame-too-small=90" in health.detail and f"undecodable={len(bad_payloads)}" in health.detail
    # every good frame tracked, by the one track started at the beginning, on the person throughout
    assert [t.frame_seq for t in rig.tracks] == sorted(scene_of)
    assert {t.track_id for t in rig.tracks} == {0}
    for t in rig.tracks:
        x, y, w, h = target_box(scene_of[t.frame_seq])
        assert t.box.iou(Box(x=x, y=y, w=w, h=h)) > 0.5, (t.frame_seq, t.box)
    assert rig.tracks[-1].pl == 0


BAD_BOXES = {
    "box-too-small": Box(x=100.0, y=100.0, w=0.001, h=0.001),
    "box-off-image": Box(x=1e6, y=1e6, w=40.0, h=80.0),
    "box-huge": Box(x=1e308, y=0.0, w=1e308, h=1e308),
}


def test_implausible_inits_never_retarget_the_tracker(rig: Rig) -> None:
    rig.good(5)
    keys = rig.bus.keys
    init = TargetInit(stamp_ns=0, seq=1, frame_seq=rig.seq - 1, box=Box(x=5.0, y=5.0, w=40.0, h=80.0), source="reid")
    bad = undecodable(init, "box.x", "box.w")
    for payload in bad:
        rig.raw(keys.target_init.key, payload)
    refused = []
    for kind, box in {**BAD_BOXES, "box-off-image ": Box(x=-300.0, y=10.0, w=330.0, h=80.0)}.items():
        rig.bus.publisher(keys.target_init).put(init.model_copy(update={"box": box, "frame_seq": rig.seq}))
        rig.good()
        ack = rig.bus.request(keys.tracker_init, init.model_copy(update={"box": box, "source": "operator"}))
        refused.append((kind.strip(), ack.ok, ack.detail))
        rig.good()
    for kind, ok, detail in refused:
        assert not ok and detail.startswith(kind), (kind, detail)
    # a re-acquisition while credible is ignored anyway; a garbage one is counted
    reacquired = Reacquired(stamp_ns=0, seq=1, frame_seq=1, box=BAD_BOXES["box-too-small"],
                            face_box=BAD_BOXES["box-too-small"], similarity=0.9, depth_m=2.0)
    for payload in undecodable(reacquired, "box.x", "similarity"):
        rig.raw(keys.reacquired.key, payload)
    rig.good(3)
    assert {t.track_id for t in rig.tracks} == {0}
    assert rig.rt.counters.rejected_kinds == {"box-too-small": 2, "box-off-image": 4, "box-huge": 2}
    assert rig.bus.rejected == len(bad) + len(undecodable(reacquired, "box.x", "similarity"))
    assert rig.tracks[-1].pl == 0
