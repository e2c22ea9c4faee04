"""Every frame a source numbered is a TargetTrack, dropped, or rejected, whatever ``seq`` a refused
frame carries (services.tracker.accounting): the bookkeeping alone, then the adapter on the memory
bus with scripted frames (forged ones among them)."""

from __future__ import annotations

import logging

import numpy as np

from services.tracker.accounting import FrameAccount
from services.tracker.adapter_settings import AdapterSettings
from shared.schemas import CameraIntrinsics, RGBDFrame
from tests.services.tracker.test_service import Harness, frame, harness

START = AdapterSettings(init_box=(40.0, 30.0, 20.0, 40.0))
TINY = CameraIntrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, width=64, height=48)


def account(*events: tuple[str, int]) -> FrameAccount:
    frames = FrameAccount(logging.getLogger("test"))
    for what, seq in events:
        getattr(frames, what)(seq)
    return frames


def test_gaps_between_frames_taken_are_missed_and_a_restart_counts_none() -> None:
    assert account(("taken", 0), ("taken", 1), ("taken", 4)).missed == 2
    assert account(("taken", 7), ("taken", 9), ("taken", 0), ("taken", 2)).missed == 2   # 8, then 1
    assert account(("taken", 5)).missed == 0   # nothing before the first frame is anyone's loss


def test_a_refused_frame_fills_its_place_in_the_next_gap_once_and_nothing_else() -> None:
    assert account(("taken", 3), ("refused", 4), ("taken", 5)).missed == 0          # stale camera frame
    assert account(("taken", 3), ("refused", 5), ("refused", 5), ("taken", 7)).missed == 2  # 4 and 6
    assert account(("taken", 999), ("refused", 2), ("taken", 1000)).missed == 0     # forged low seq
    assert account(("taken", 999), ("refused", 10**9), ("taken", 1001)).missed == 1  # forged far-off seq
    assert account(("taken", 3), ("refused", 3), ("refused", 1), ("taken", 4)).missed == 0


def forged(seq: int, stamp_ns: int | None = None, tiny: bool = False) -> RGBDFrame:
    good = frame(seq)
    if tiny:
        return RGBDFrame(stamp_ns=good.stamp_ns, seq=seq, intrinsics=TINY, rgb=np.zeros((48, 64, 3), np.uint8))
    return good if stamp_ns is None else good.model_copy(update={"stamp_ns": stamp_ns})


def accounted(h: Harness, numbered: int) -> None:
    c = h.rt.counters
    assert len(h.tracks) + c.dropped + c.rejected == numbered, (len(h.tracks), c.dropped, c.rejected)


def test_a_forged_frame_numbered_low_does_not_inflate_dropped() -> None:
    with harness([10.0], START) as h:
        for seq in range(10):
            h.send(seq)
        h.frames.put(forged(2, tiny=True))       # refused at the gate: 64x48
        assert h.service.poll(timeout=0.0) is None
        for seq in range(10, 15):
            h.send(seq)
        c = h.rt.counters
        assert c.rejected_kinds == {"frame-too-small": 1}
        assert c.dropped == 0   # it was 7: frame 10 looked like the 8th frame after a restart at 2
        assert [t.frame_seq for t in h.tracks] == list(range(15))
        accounted(h, 16)


def test_a_forged_frame_numbered_far_ahead_adds_no_gap_and_hides_none() -> None:
    with harness([10.0], START) as h:
        for seq in range(5):
            h.send(seq)
        h.frames.put(forged(10**9, tiny=True))
        h.service.poll(timeout=0.0)
        h.send(5, 6)   # 5 is overwritten in the latest-only slot before the loop reads it
        assert h.rt.counters.dropped == 1   # it was 999999995: the gap up to the forged number
        accounted(h, 8)


def test_a_stale_camera_frame_is_rejected_once_not_also_dropped() -> None:
    with harness([10.0], START) as h:
        for seq in range(15):
            h.send(seq)
        h.frames.put(forged(15, stamp_ns=0))     # the next number, captured 1.5 s ago
        h.service.poll(timeout=0.0)
        h.send(16)
        c = h.rt.counters
        assert c.rejected_kinds == {"frame-stale": 1} and c.dropped == 0
        accounted(h, 17)


def test_a_frame_the_tracker_fails_on_moves_no_bookkeeping() -> None:
    with harness([10.0], START, fail_on_frame=2) as h:   # the third track() raises
        h.send(0)
        h.send(1)
        h.send(2)
        h.frames.put(forged(500, stamp_ns=frame(3).stamp_ns))   # plausible but for its number
        assert h.service.poll(timeout=0.0) is None and h.rt.counters.rejected == 1
        h.send(3, 4)
        assert h.rt.counters.dropped == 1   # frame 3; it was 497, the gap up to the forged number
        assert [t.frame_seq for t in h.tracks] == [0, 1, 2, 4]
        accounted(h, 6)
