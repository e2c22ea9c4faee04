"""The bus adapter driven through shared.membus.MemoryBus (no Zenoh), one loop turn at a time."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from services.tracker.adapter_settings import AdapterSettings
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import TrackerService
from shared.codec import encode
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import (
    Box,
    CameraIntrinsics,
    GroundTruth,
    IdentityCheck,
    Reacquired,
    RGBDFrame,
    TargetInit,
    TargetTrack,
)
from shared.settings import BusSettings
from tests.services.tracker.fakes import TrackerFactory

CRED = CredibilitySettings(warmup_frames=3, w_min=0.5, w_max=0.8, k_low=2, k_recover=2, t_lost_s=0.3)
INTRINSICS = CameraIntrinsics(fx=100.0, fy=100.0, cx=80.0, cy=60.0, width=160, height=120)
BOX = Box(x=40.0, y=30.0, w=20.0, h=40.0)


def frame(seq: int, depth: bool = False) -> RGBDFrame:
    rgb = np.full((120, 160, 3), seq % 256, np.uint8)
    return RGBDFrame(stamp_ns=seq * 100_000_000, seq=seq, intrinsics=INTRINSICS, rgb=rgb,
                     depth=np.full((120, 160), 2000, np.uint16) if depth else None)


def init(frame_seq: int, box: Box = BOX, source: str = "operator") -> TargetInit:
    return TargetInit(stamp_ns=0, seq=0, frame_seq=frame_seq, box=box, source=source)


class Harness:
    def __init__(self, bus: MemoryBus, service: TrackerService, factory: TrackerFactory,
                 rt: ServiceRuntime) -> None:
        self.bus, self.service, self.factory, self.rt = bus, service, factory, rt
        self.tracks: list[TargetTrack] = []
        self.frames = bus.publisher(bus.keys.frames)

    def send(self, *seqs: int, depth: bool = False) -> TargetTrack | None:
        for seq in seqs:
            self.frames.put(frame(seq, depth))
        return self.service.poll(timeout=0.0)


@contextmanager
def harness(psrs: list[float], settings: AdapterSettings | None = None,
            fail_on_frame: int | None = None) -> Iterator[Harness]:
    bus = MemoryBus()
    factory = TrackerFactory(psrs, fail_on_frame)
    following = Following(FollowingSettings(credibility=CRED), factory)
    runtime = ServiceRuntime("tracker", BusSettings(), bus=bus, handle_signals=False, health_period=60.0)
    with runtime as rt, TrackerService(rt, following, settings or AdapterSettings()) as service:
        h = Harness(bus, service, factory, rt)
        with bus.subscribe(bus.keys.tracks, h.tracks.append):
            yield h


def test_every_frame_gives_a_track_or_is_counted_dropped() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        sent = 0
        for seq in range(10):
            h.send(seq)
            sent += 1
        h.send(10, 11, 12)  # three frames before one loop turn: two are overwritten
        sent += 3
        c = h.rt.counters
        assert len(h.tracks) == c.frames_out == 11
        assert c.dropped == 2
        assert len(h.tracks) + c.dropped == sent
        assert [t.frame_seq for t in h.tracks] == list(range(10)) + [12]  # never a stale frame
        assert h.tracks[0].learned and h.tracks[0].track_id == 0


def test_track_fields_are_filled() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        h.send(0, depth=True)
        track = h.send(1, depth=True)
        assert track is not None and h.tracks[-1] == track
        assert track.center == (50.0, 50.0)
        assert track.depth_m == pytest.approx(2.0)
        assert track.psr == pytest.approx(10.0, rel=0.01) and track.psr_aver == pytest.approx(track.psr)
        assert track.pl == 0 and track.learned and track.latency_ms >= 0.0
        assert track.stamp_ns == frame(1).stamp_ns and track.frame_seq == 1


def test_malformed_frame_is_rejected_and_counted_service_continues() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        h.send(0)
        bad = RGBDFrame.model_construct(stamp_ns=1, seq=1, schema_version=1, type="rgbd_frame",
                                        frame_id="camera", intrinsics=INTRINSICS,
                                        rgb=np.zeros((10, 10, 3), np.uint8), depth=None)
        h.bus.put_raw(h.bus.keys.frames.key, encode(bad))
        h.bus.put_raw(h.bus.keys.frames.key, b"\x93not a message")
        assert h.service.poll(timeout=0.0) is None  # the newest (garbage) is rejected on read
        assert h.send(2) is not None
        assert h.bus.rejected == 1  # the overwritten one was never decoded: counted dropped
        assert h.rt.counters.dropped == 1
        assert h.rt.health().rejected == 1
        assert [t.frame_seq for t in h.tracks] == [0, 2]


def test_tracker_failure_is_counted_rejected_and_loop_continues() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0)), fail_on_frame=1) as h:
        h.send(0)
        h.send(1)
        assert h.send(2) is None  # the tracker raises on its second track()
        assert h.send(3) is not None
        assert h.rt.counters.rejected == 1 and h.rt.health().rejected == 1
        assert [t.frame_seq for t in h.tracks] == [0, 1, 3]


def test_frames_without_target_are_counted_dropped_until_operator_init() -> None:
    with harness([10.0]) as h:
        assert h.send(0) is None and h.send(1) is None
        assert h.rt.counters.dropped == 2 and not h.tracks
        ack = h.bus.request(h.bus.keys.tracker_init, init(2))
        assert ack.ok
        assert h.send(2) is not None
        assert h.tracks[0].frame_seq == 2 and h.tracks[0].box == BOX
        assert len(h.tracks) + h.rt.counters.dropped == 3


def test_operator_box_outside_image_refused() -> None:
    with harness([10.0]) as h:
        h.send(0)
        ack = h.bus.request(h.bus.keys.tracker_init, init(1, Box(x=500.0, y=10.0, w=20.0, h=20.0)))
        assert not ack.ok and "outside" in ack.detail
        assert h.send(1) is None


def test_init_on_a_remembered_frame_then_track_the_current_one() -> None:
    with harness([10.0]) as h:
        for seq in range(5):
            h.send(seq)
        h.bus.publisher(h.bus.keys.target_init).put(init(2, source="reid"))
        track = h.send(5)
        tracker = h.factory.made[0]
        assert int(tracker.init_images[0][0, 0, 0]) == 2  # started on frame 2's image
        assert tracker.calls == ["initialize", "track", "learn"]  # frame 5 was tracked
        assert track is not None and track.frame_seq == 5


def test_init_waits_for_its_frame() -> None:
    with harness([10.0]) as h:
        h.bus.publisher(h.bus.keys.target_init).put(init(3))
        assert h.send(1) is None and h.send(2) is None
        assert h.send(3) is not None and h.tracks[0].frame_seq == 3


def test_init_from_groundtruth() -> None:
    with harness([10.0], AdapterSettings(init_from_groundtruth=True)) as h:
        truth = h.bus.publisher(h.bus.keys.ground_truth)
        truth.put(GroundTruth(stamp_ns=0, seq=0, frame_seq=0, target_box=None, visible_fraction=0.0))
        truth.put(GroundTruth(stamp_ns=0, seq=1, frame_seq=1, target_box=BOX, visible_fraction=1.0))
        assert h.send(0) is None
        assert h.send(1) is not None and h.tracks[0].box == BOX


def test_pl2_keeps_tracking_without_learning_and_reacquired_reinitialises() -> None:
    psrs = [10.0] * 4 + [3.0] * 30
    with harness(psrs, AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        reacquired = h.bus.publisher(h.bus.keys.reacquired)
        found = Reacquired(stamp_ns=0, seq=0, frame_seq=2, box=Box(x=10.0, y=10.0, w=30.0, h=60.0),
                           face_box=Box(x=15.0, y=12.0, w=10.0, h=10.0), similarity=0.8, depth_m=2.0)
        for seq in range(3):
            h.send(seq)
        reacquired.put(found)  # PL = 0: ignored
        for seq in range(3, 12):
            h.send(seq)
        assert h.service.ignored_reacquired == 1
        assert h.tracks[-1].pl == 2 and h.tracks[-1].track_id == 0
        assert all(not t.learned for t in h.tracks if t.pl >= 1)
        reacquired.put(found.model_copy(update={"frame_seq": 12}))
        track = h.send(12)
        assert track is not None and track.track_id == 1 and track.pl == 0
        assert track.box == found.box and len(h.factory.made) == 2


def test_health_reports_counters() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        h.send(0)
        h.send(1, 2)
        health = h.rt.health()
        assert (health.frames_in, health.frames_out, health.dropped) == (2, 2, 1)
        assert health.service == "tracker"


def test_failed_init_is_counted_and_the_old_target_kept() -> None:
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        h.send(0)
        h.bus.publisher(h.bus.keys.target_init).put(init(1, Box(x=900.0, y=10.0, w=20.0, h=20.0)))
        track = h.send(1)
        assert track is not None and track.track_id == 0 and track.frame_seq == 1
        assert h.rt.counters.rejected == 1


def test_command_line() -> None:
    from services.tracker.__main__ import NODE
    from shared.node import settings_of

    settings = settings_of(NODE, ["--init-box", "1,2,30,40", "--t-lost-s", "2.5", "--no-high-confidence-update"])
    assert settings.adapter.init_box == (1.0, 2.0, 30.0, 40.0)
    assert settings.following.credibility.t_lost_s == 2.5 and not settings.following.high_confidence_update
    for bad in (["--init-box", "1,2,3"], ["--init-box", "1,2,0,4"], ["--t-lost-s", "0"],
                ["--init-box", "1,2,3,4", "--init-from-groundtruth"]):
        with pytest.raises(SystemExit):
            settings_of(NODE, bad)



def test_a_burst_of_frames_of_another_size_is_rejected_and_tracking_goes_on() -> None:
    """Two seconds of 64x48 frames in the stream: counted as rejected, not tracked (they would
    move the target out of the real image), and the next real frame is tracked as before."""
    with harness([10.0], AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        for seq in range(3):
            h.send(seq)
        tiny = CameraIntrinsics(fx=40.0, fy=40.0, cx=32.0, cy=24.0, width=64, height=48)
        for seq in range(3, 63):
            h.frames.put(RGBDFrame(stamp_ns=seq * 100_000_000, seq=seq, intrinsics=tiny,
                                   rgb=np.zeros((48, 64, 3), np.uint8)))
            assert h.service.poll(timeout=0.0) is None
        assert h.rt.counters.rejected == 60
        # the next real frame, stamped as if the burst took no time (the test sends it at once:
        # a frame stamped 6 s on would be refused as ahead of the capture clock)
        h.frames.put(frame(63).model_copy(update={"stamp_ns": frame(3).stamp_ns}))
        track = h.service.poll(timeout=0.0)
        assert track is not None and track.frame_seq == 63 and track.track_id == 0
        assert track.box == h.tracks[2].box        # the fake tracker's box, untouched by the burst


def _check(track_id: int, verdict: str, frame_seq: int) -> IdentityCheck:
    return IdentityCheck(stamp_ns=frame_seq * 100_000_000, seq=frame_seq, frame_seq=frame_seq, track_id=track_id,
                         verdict=verdict, similarity=0.05, detail="test")  # type: ignore[arg-type]


def test_identity_checks_failed_gives_pl1_at_once_mismatch_pl2_and_no_learning() -> None:
    with harness([10.0] * 40, AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))) as h:
        checks = h.bus.publisher(h.bus.keys.identity_check)
        for seq in range(6):
            h.send(seq)
        assert h.tracks[-1].pl == 0 and h.tracks[-1].learned
        checks.put(_check(0, "confirmed", 5))
        checks.put(_check(7, "failed", 5))          # another track's: ignored
        assert (t := h.send(6)) is not None and t.pl == 0 and t.learned
        checks.put(_check(0, "failed", 6))
        track = h.send(7)
        assert track is not None and track.pl == 1 and not track.learned
        checks.put(_check(0, "mismatch", 7))
        track = h.send(8)
        assert track is not None and track.pl == 2 and not track.learned
        for seq in range(9, 15):                     # a high PSR does not end PL 2: re-id does
            h.send(seq)
        assert all(t.pl == 2 and not t.learned for t in h.tracks[-6:])
        assert h.service.identity_failures == 2


def test_a_forged_init_does_not_displace_a_good_one_waiting_for_its_frame() -> None:
    """Issue 14: implausible inits are refused when they arrive, so a flood of them while re-id's
    init waits for its frame leaves that init pending."""
    with harness([10.0]) as h:
        h.send(0)
        inits = h.bus.publisher(h.bus.keys.target_init)
        inits.put(init(3, source="reid"))
        inits.put(init(3, Box(x=100.0, y=100.0, w=0.001, h=0.001), source="reid"))
        inits.put(init(3, Box(x=1e6, y=1e6, w=50.0, h=100.0), source="reid"))
        assert h.send(1) is None and h.send(2) is None
        track = h.send(3)
        assert track is not None and track.frame_seq == 3 and track.box == BOX
        assert h.service.rejections.count("box-too-small") == 1 and h.service.rejections.count("box-off-image") == 1
