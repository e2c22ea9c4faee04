"""Bad input on every key re-id reads: frames, tracks and the enrol queryable.

Frames: garbage, truncations, tiny 64x48 frames, a size change mid-stream. Tracks: garbage and
schema-valid implausible ones (centre 1e6 px off the image, NaN centre, depth 1e308). Enrol
requests with a box of 0.001 px, 1e308 px or off the image are refused with a failed Ack. Every
refusal is counted in Health by kind and re-id goes on with the next good frames.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from services.reid.core import ReidCore
from services.reid.faces import FaceModels
from services.reid.models import locate_models
from services.reid.service import ReidService
from services.reid.settings import ReidSettings
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, CameraIntrinsics, EnrolRequest, RGBDFrame, TargetTrack
from shared.settings import BusSettings
from tests.services.bad_input import undecodable

INTRINSICS = CameraIntrinsics(fx=300.0, fy=300.0, cx=160.0, cy=120.0, width=320, height=240)


@pytest.fixture(scope="module")
def face_models() -> FaceModels:
    return FaceModels(locate_models())


def frame(seq: int, intrinsics: CameraIntrinsics = INTRINSICS) -> RGBDFrame:
    return RGBDFrame(stamp_ns=seq * 33_333_333, seq=seq, intrinsics=intrinsics,
                     rgb=np.full((intrinsics.height, intrinsics.width, 3), 90, np.uint8))


def track(seq: int, **update: object) -> TargetTrack:
    good = TargetTrack(stamp_ns=seq * 33_333_333, seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=140.0, y=60.0, w=40.0, h=120.0), center=(160.0, 120.0), depth_m=2.0,
                       psr=9.0, psr_aver=9.0, pl=0, learned=True, latency_ms=5.0)
    return good.model_copy(update=update)


def test_bad_frames_tracks_and_enrol_boxes_are_refused_and_counted(face_models: FaceModels,
                                                                    tmp_path: Path) -> None:
    settings = ReidSettings(gallery_path=tmp_path / "gallery.npz", enrol_on_start=False)
    bus = MemoryBus()
    with ServiceRuntime("reid", BusSettings(), bus=bus, handle_signals=False, health_period=60.0) as rt, \
            ReidService(rt, ReidCore(settings, face_models, None), settings) as service:
        frames, tracks = bus.publisher(bus.keys.frames), bus.publisher(bus.keys.tracks)
        seq = 0

        def send(message: RGBDFrame | None = None) -> None:
            nonlocal seq
            frames.put(message or frame(seq))
            seq += 1
            service.poll(timeout=0.0)

        send()
        bad_frames = undecodable(frame(0))
        for payload in bad_frames:
            bus.put_raw(bus.keys.frames.key, payload)
            service.poll(timeout=0.0)
        tiny = CameraIntrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width=64, height=48)
        for _ in range(10):
            send(frame(seq, tiny))
        send(frame(seq, INTRINSICS.model_copy(update={"width": 640, "height": 480, "cx": 320.0, "cy": 240.0})))
        bad_tracks = undecodable(track(1), "box.x")
        for payload in bad_tracks:
            bus.put_raw(bus.keys.tracks.key, payload)
        for update in ({"center": (1e6, 120.0)}, {"center": (math.nan, 0.0)}, {"depth_m": 1e308}):
            tracks.put(track(seq, **update))
            send()
        acks = {kind: bus.request(bus.keys.enrol, EnrolRequest(stamp_ns=1, seq=1, box=box))
                for kind, box in {"box-too-small": Box(x=10.0, y=10.0, w=0.001, h=0.001),
                                  "box-huge": Box(x=1e308, y=0.0, w=1e308, h=1.0),
                                  "box-off-image": Box(x=1e6, y=1e6, w=50.0, h=50.0)}.items()}
        good_ack = bus.request(bus.keys.enrol, EnrolRequest(stamp_ns=1, seq=2, box=Box(x=100, y=50, w=80, h=80)))
        send()
        health = rt.health()
    for kind, ack in acks.items():
        assert not ack.ok and ack.detail.startswith(kind)
    assert good_ack.ok
    assert dict(rt.counters.rejected_kinds) == {
        "frame-too-small": 10, "frame-geometry-changed": 1, "track-off-image": 1, "track-not-finite": 1,
        "track-depth-out-of-range": 1, "box-too-small": 1, "box-huge": 1, "box-off-image": 1}
    assert bus.rejected == len(bad_frames) + len(bad_tracks)
    assert health.rejected == 17 + len(bad_frames) + len(bad_tracks)
    assert rt.counters.frames_out == 5      # the good frames were processed
