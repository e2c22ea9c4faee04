"""A tracker fed frames but given no target says so within a second, once, and how to give one."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from services.tracker.adapter_settings import AdapterSettings
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.following import Following, FollowingSettings
from services.tracker.inits import NO_TARGET_WARN_S
from services.tracker.service import TrackerService
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, CameraIntrinsics, RGBDFrame, TargetInit
from shared.settings import BusSettings
from tests.services.tracker.fakes import TrackerFactory

INTRINSICS = CameraIntrinsics(fx=100.0, fy=100.0, cx=80.0, cy=60.0, width=160, height=120)
CRED = CredibilitySettings(warmup_frames=3, w_min=0.5, w_max=0.8, k_low=2, k_recover=2, t_lost_s=0.3)


def _frame(seq: int) -> RGBDFrame:
    return RGBDFrame(stamp_ns=seq * 100_000_000, seq=seq, intrinsics=INTRINSICS,
                     rgb=np.full((120, 160, 3), seq % 256, np.uint8))


def test_no_target_warning_after_a_second_of_frames_once_with_the_ways_to_give_one(
        caplog: pytest.LogCaptureFixture) -> None:
    now = [100.0]
    bus = MemoryBus()
    following = Following(FollowingSettings(credibility=CRED), TrackerFactory([10.0]))
    runtime = ServiceRuntime("tracker", BusSettings(), bus=bus, handle_signals=False, health_period=60.0)
    settings = AdapterSettings()
    with caplog.at_level(logging.WARNING, "humanfollow.tracker"), runtime as rt, \
            TrackerService(rt, following, settings, clock=lambda: now[0]) as service:
        frames = bus.publisher(bus.keys.frames)

        def turn(seq: int, dt: float = 0.1) -> object:
            frames.put(_frame(seq))
            result = service.poll(timeout=0.0)
            now[0] += dt
            return result

        said = lambda: [r.getMessage() for r in caplog.records if "no target" in r.getMessage()]  # noqa: E731
        for seq in range(int(NO_TARGET_WARN_S / 0.1)):  # 0.0 .. 0.9 s: not yet
            assert turn(seq) is None
        assert said() == []
        for seq in range(10, 30):
            assert turn(seq) is None
        assert len(said()) == 1
        message = said()[0]
        for way in ("reid/init", "tracker/init", "--init-box", "--init-from-groundtruth"):
            assert way in message
        bus.publisher(bus.keys.target_init).put(
            TargetInit(stamp_ns=0, seq=1, frame_seq=30, box=Box(x=40, y=30, w=20, h=40), source="operator"))
        assert turn(30) is not None and len(said()) == 1
