"""Bad input on the track key, with motion's loop running on the memory bus.

Garbage, truncations and NaN boxes (undecodable); schema-valid implausible tracks (centre 1e6 px
off the image, NaN/inf centre, depth 1e308, depth 1 cm, inf PSR); a burst 12 s old after the
tracker froze; a flood of tracks at ~1 kHz. Motion must keep publishing, every command finite and
within its limits, never faster than ``max_rate_hz``, never following an implausible or stale
track, and count every refusal in Health by kind.
"""

from __future__ import annotations

import math
import threading
import time

from services.motion.core import MotionCore, MotionSettings
from services.motion.service import run_motion
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, TargetTrack, VelocityCommand
from shared.settings import BusSettings
from tests.services.bad_input import undecodable

SETTINGS = MotionSettings()


def track(seq: int, stamp_s: float, **update: object) -> TargetTrack:
    good = TargetTrack(stamp_ns=int(stamp_s * 1e9), seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=280.0, y=140.0, w=80.0, h=200.0), center=(319.5, 239.5), depth_m=3.0,
                       psr=12.0, psr_aver=11.0, pl=0, learned=True, latency_ms=15.0)
    return good.model_copy(update=update)


IMPLAUSIBLE = {
    "track-off-image": [{"center": (1e6, 239.5)}, {"center": (-1e6, -1e6)}],
    "track-not-finite": [{"center": (math.nan, 239.5)}, {"center": (319.5, math.inf)}, {"depth_m": math.nan},
                         {"psr": math.inf}],
    "track-depth-out-of-range": [{"depth_m": 1e308}, {"depth_m": 0.01}, {"depth_m": -7.0}],
}


class Motion:
    def __init__(self) -> None:
        self.bus = MemoryBus()
        self.commands: list[tuple[float, VelocityCommand]] = []
        self._sub = self.bus.subscribe(self.bus.keys.cmd_vel, lambda c: self.commands.append((time.monotonic(), c)))
        self.rt = ServiceRuntime("motion", BusSettings(), bus=self.bus, handle_signals=False, health_period=60.0)
        self.rt.__enter__()
        self.thread = threading.Thread(target=run_motion, args=(MotionCore(SETTINGS), self.bus, self.rt.stopping,
                                                                self.rt.counters))
        self.thread.start()
        self.tracks = self.bus.publisher(self.bus.keys.tracks)

    def close(self) -> None:
        self.rt.__exit__(None, None, None)
        self.thread.join(2.0)
        self._sub.close()

    def since(self, t: float) -> list[VelocityCommand]:
        return [c for ts, c in list(self.commands) if ts >= t]


def within_limits(command: VelocityCommand) -> bool:
    c = SETTINGS.controller
    return (math.isfinite(command.linear) and math.isfinite(command.angular)
            and -c.max_reverse_mps <= command.linear <= c.max_linear_mps and abs(command.angular) <= c.max_angular_rps)


def test_implausible_tracks_are_refused_counted_and_never_followed() -> None:
    motion = Motion()
    try:
        time.sleep(0.1)
        sample = track(1, time.monotonic())
        bad_payloads = undecodable(sample, "box.x", "box.w")
        start = time.monotonic()
        seq = 0
        sent: dict[str, int] = {}
        while time.monotonic() - start < 1.5:
            for kind, updates in IMPLAUSIBLE.items():
                for update in updates:
                    seq += 1
                    motion.tracks.put(track(seq, time.monotonic(), **update))
                    sent[kind] = sent.get(kind, 0) + 1
                    time.sleep(0.012)
        for payload in bad_payloads:
            motion.bus.put_raw(motion.bus.keys.tracks.key, payload)
            time.sleep(0.005)
        time.sleep(0.2)
        commands = motion.since(start)
        counters = dict(motion.rt.counters.rejected_kinds)
        health = motion.rt.health()
    finally:
        motion.close()
    assert len(commands) >= 25 and all(within_limits(c) for c in commands)
    assert all(c.linear == 0.0 and c.angular == 0.0 and c.reason == "stopped-stale" for c in commands)
    # the Latest slot keeps only the newest unread track: each kind is refused many times, none followed
    assert set(counters) == set(IMPLAUSIBLE) and all(n >= 10 for n in counters.values()), counters
    assert motion.bus.rejected == len(bad_payloads)
    assert health.rejected == sum(counters.values()) + len(bad_payloads)
    assert all(kind in health.detail for kind in IMPLAUSIBLE) and "undecodable=" in health.detail


def test_a_backlog_after_a_tracker_freeze_is_not_followed_and_live_tracks_are() -> None:
    motion = Motion()
    try:
        seq = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:                 # live tracks at 30 Hz
            seq += 1
            motion.tracks.put(track(seq, time.monotonic()))
            time.sleep(1 / 30)
        frozen_at = time.monotonic()
        time.sleep(2.0)                                    # the tracker freezes for 2 s (stale_after_s: 0.3 s)
        burst_start = time.monotonic()
        for i in range(30):                                # then delivers the tracks of the first second at once
            seq += 1
            motion.tracks.put(track(seq, frozen_at + i / 30))
            time.sleep(0.002)
        burst_end = time.monotonic()
        time.sleep(0.3)
        during = motion.since(burst_start)
        for _ in range(30):                                # and live ones again
            seq += 1
            motion.tracks.put(track(seq, time.monotonic()))
            time.sleep(1 / 30)
        after = motion.since(time.monotonic() - 0.3)
        stale = motion.rt.counters.rejected_kinds["track-stale"]
    finally:
        motion.close()
    assert stale >= 1
    assert all(c.reason == "stopped-stale" and c.linear == 0.0 for c in during), [c.reason for c in during]
    assert burst_end - burst_start < SETTINGS.controller.stale_after_s
    assert after and all(c.reason in ("following", "limit") and c.linear > 0.0 for c in after)


def test_a_flood_of_tracks_does_not_flood_the_base() -> None:
    motion = Motion()
    try:
        time.sleep(0.1)
        start = time.monotonic()
        seq = 0
        while time.monotonic() - start < 1.0:
            seq += 1
            motion.tracks.put(track(seq, time.monotonic()))
            if seq % 5 == 0:
                time.sleep(0.001)
        end = time.monotonic()
        commands = motion.since(start)
    finally:
        motion.close()
    rate = len([c for c in commands]) / (end - start)
    assert seq > 300  # a flood: many times the command rate (more than 1000/s on an idle machine)
    assert rate <= SETTINGS.max_rate_hz * 1.05 + 1, (rate, seq)
    assert all(within_limits(c) for c in commands)
