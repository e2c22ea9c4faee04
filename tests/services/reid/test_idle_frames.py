"""Idle at PL 0, re-id reads a frame only when the identity check or the body refresh is due
(issue 18's cost): the others are dropped unread, and a frame of another size is still read and gated."""

from __future__ import annotations

import numpy as np

from services.reid.core import ReidCore
from services.reid.gallery import Gallery
from services.reid.service import ReidService
from services.reid.settings import ReidSettings
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import TargetTrack
from shared.settings import BusSettings
from tests.services.reid.conftest import make_frame
from tests.services.reid.test_identity_core import BOX, HERS, UNIT, CropFaces

FPS = 10


def run(pl: int, skip: bool = True, tiny_at: int | None = None,
        face: np.ndarray = UNIT[0]) -> tuple[CropFaces, ServiceRuntime, ReidService]:
    """Three seconds at ``FPS`` with a track of every frame at ``pl`` and a face of embedding ``face``
    on the box; the body refresh is off, the identity check at its default 1 Hz; a 64x48 frame
    replaces frame ``tiny_at``."""
    settings = ReidSettings(enrol_on_start=False, skip_idle_frames=skip, body={"enabled": False})
    faces = CropFaces({HERS: face})
    core = ReidCore(settings, faces, Gallery("her", UNIT[:2], "fake"))
    bus = MemoryBus()
    clock = [100.0]
    with ServiceRuntime("reid", BusSettings(), bus=bus, handle_signals=False, health_period=60.0) as rt, \
            ReidService(rt, core, settings, lambda: clock[0]) as service:
        frames, tracks = bus.publisher(bus.keys.frames), bus.publisher(bus.keys.tracks)
        for seq in range(1, 3 * FPS + 1):
            clock[0] = 100.0 + (seq - 1) / FPS
            tracks.put(TargetTrack(stamp_ns=int(clock[0] * 1e9), seq=seq, frame_seq=seq - 1, track_id=1, box=BOX,
                                   center=BOX.center, depth_m=2.0, psr=9.0, psr_aver=9.0, pl=pl, learned=pl == 0,
                                   latency_ms=5.0))
            rgb = np.zeros((48, 64, 3) if seq == tiny_at else (480, 640, 3), np.uint8)
            frames.put(make_frame(rgb, seq, stamp_ns=int(clock[0] * 1e9)))
            service.poll(timeout=0.0)
    return faces, rt, service


def test_idle_frames_are_skipped_unread_between_identity_checks() -> None:
    faces, rt, service = run(pl=0)
    assert len(faces.sizes) == 3                   # one check a second, as when every frame was read
    assert rt.counters.frames_in == 3 * FPS        # every frame counted in
    assert rt.counters.frames_out == 3             # the three checks' (the first frame is the first check's)
    assert service._frames.skipped == 3 * FPS - 3


def test_every_frame_is_read_when_skipping_is_off_or_re_id_searches() -> None:
    for pl, skip in ((0, False), (2, True)):   # at PL 2 a face not hers: the search goes on
        _, rt, service = run(pl=pl, skip=skip, face=UNIT[0] if pl == 0 else UNIT[5])
        assert rt.counters.frames_out == 3 * FPS and service._frames.skipped == 0, (pl, skip)


def test_a_frame_of_another_size_is_read_and_refused_even_when_nothing_is_due() -> None:
    faces, rt, service = run(pl=0, tiny_at=5)      # 0.4 s: between two checks
    assert dict(rt.counters.rejected_kinds) == {"frame-too-small": 1}
    assert len(faces.sizes) == 3 and service._frames.skipped == 3 * FPS - 4
