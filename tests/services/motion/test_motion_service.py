"""The motion adapter over shared.membus.MemoryBus: fixed-rate commands, zeros with reasons."""

from __future__ import annotations

import threading
import time

import pytest

from services.motion.core import MotionCore, MotionSettings
from services.motion.service import MotionLoop, run_motion
from shared.membus import MemoryBus
from shared.runtime import ServiceRuntime
from shared.schemas import Box, Health, TargetTrack, VelocityCommand
from shared.settings import BusSettings


def track(seq: int, stamp_s: float, depth: float = 3.0, pl: int = 0, u: float = 319.5) -> TargetTrack:
    return TargetTrack(stamp_ns=int(stamp_s * 1e9), seq=seq, frame_seq=seq, track_id=1,
                       box=Box(x=u - 40, y=140, w=80, h=200), center=(u, 239.5), depth_m=depth,
                       psr=12.0, psr_aver=11.0, pl=pl, learned=pl == 0, latency_ms=15.0)  # type: ignore[arg-type]


_DEFAULT_SETTINGS = MotionSettings()


class Running:
    """run_motion on a MemoryBus in a background thread, with the commands collected."""

    def __init__(self, settings: MotionSettings = _DEFAULT_SETTINGS) -> None:
        self.bus = MemoryBus()
        self.stopping = threading.Event()
        self.commands: list[tuple[float, VelocityCommand]] = []
        self._sub = self.bus.subscribe(self.bus.keys.cmd_vel,
                                       lambda c: self.commands.append((time.monotonic(), c)))
        self.thread = threading.Thread(target=run_motion, args=(MotionCore(settings), self.bus, self.stopping))

    def __enter__(self) -> Running:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stopping.set()
        self.thread.join(2.0)
        self._sub.close()

    def since(self, t: float) -> list[tuple[float, VelocityCommand]]:
        return [(ts, c) for ts, c in list(self.commands) if ts >= t]


def feed(run: Running, seconds: float, hz: float = 30.0, **kwargs: object) -> float:
    publisher = run.bus.publisher(run.bus.keys.tracks)
    t_end = time.monotonic() + seconds
    seq = 0
    while time.monotonic() < t_end:
        seq += 1
        publisher.put(track(seq, time.monotonic(), **kwargs))  # type: ignore[arg-type]
        time.sleep(1.0 / hz)
    return time.monotonic()


def test_without_tracks_it_publishes_zeros_at_the_fixed_rate_with_reason_stale() -> None:
    with Running() as run:
        time.sleep(0.2)
        t0 = time.monotonic()
        time.sleep(1.0)
        window = [c for ts, c in run.since(t0) if ts < t0 + 1.0]
    assert 16 <= len(window) <= 22  # 20 Hz; a loaded CI machine may wake a little late
    assert all(c.linear == 0.0 and c.angular == 0.0 and c.reason == "stopped-stale" for c in window)
    seqs = [c.seq for c in window]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


def test_follows_a_credible_track_then_a_dead_tracker_gives_zeros_within_0_5_s() -> None:
    with Running() as run:
        t_dead = feed(run, 1.5)
        moving = [c for _, c in run.since(t_dead - 0.3)]
        assert moving and all(c.reason in ("following", "limit") and c.linear > 0.2 for c in moving)
        time.sleep(0.7)
        after = run.since(t_dead)
    zero_times = [ts - t_dead for ts, c in after if c.linear == 0.0 and c.angular == 0.0]
    assert zero_times and zero_times[0] <= 0.5
    assert all(c.linear == 0.0 for ts, c in after if ts - t_dead >= zero_times[0])
    assert after[-1][1].reason == "stopped-stale"
    gaps = [b - a for (a, _), (b, _) in zip(after, after[1:])]
    assert max(gaps) < 0.12  # the heartbeat (50 ms) keeps going after the tracks stop


def test_pl_1_stops_with_reason_lost_while_tracks_keep_coming() -> None:
    with Running() as run:
        feed(run, 1.0)
        t_lost = feed(run, 0.6, pl=1)
        lost = run.since(t_lost - 0.3)
    assert all(c.reason == "stopped-lost" and c.linear == 0.0 for _, c in lost)


def test_a_command_follows_each_track_immediately() -> None:
    clock = [100.0]
    tracks: list[TargetTrack | None] = [None, track(1, 5.0), None]
    sent: list[VelocityCommand] = []

    class Source:
        def get(self, timeout: float | None = None) -> TargetTrack | None:
            item = tracks.pop(0) if tracks else None
            if item is None and timeout:
                clock[0] += timeout
            return item

    class Sink:
        def put(self, message: VelocityCommand) -> None:
            sent.append(message)

    settings = MotionSettings()
    loop = MotionLoop(MotionCore(settings), Source(), Sink(), clock=lambda: clock[0])
    assert loop.run_once() is not None  # first heartbeat is due at once
    assert sent[0].reason == "stopped-stale"
    command = loop.run_once()  # a track: published without waiting for the heartbeat
    assert command is not None and command.stamp_ns == 5_000_000_000 and clock[0] == 100.0
    assert command.reason in ("following", "limit")
    assert loop.run_once() is not None and clock[0] == pytest.approx(100.0 + 1.0 / settings.rate_hz)
    assert loop.stop().linear == 0.0


def test_garbage_on_the_track_key_is_rejected_and_the_service_keeps_commanding() -> None:
    with Running() as run:
        time.sleep(0.1)
        run.bus.put_raw(run.bus.keys.tracks.key, b"\x93not a track")
        t0 = time.monotonic()
        time.sleep(0.3)
        assert run.bus.rejected == 1
        assert len(run.since(t0)) >= 5


def test_nan_depth_track_is_not_followed() -> None:
    with Running() as run:
        t_end = feed(run, 0.5, depth=float("nan"))
        cmds = run.since(t_end - 0.3)
    # refused as implausible (shared.plausibility): as if no track had come
    assert cmds and all(c.linear == 0.0 and c.reason == "stopped-stale" for _, c in cmds)


def test_under_the_service_runtime_it_reports_health() -> None:
    bus = MemoryBus()
    health: list[Health] = []
    with bus.subscribe(bus.keys.health("motion"), health.append), \
            ServiceRuntime("motion", BusSettings(), bus=bus, handle_signals=False, health_period=0.1) as rt:
        worker = threading.Thread(target=run_motion,
                                  args=(MotionCore(MotionSettings()), rt.bus, rt.stopping, rt.counters))
        worker.start()
        time.sleep(0.35)
        rt.stopping.set()
        worker.join(2.0)
    assert any(h.frames_out > 0 for h in health)


def _paced_loop(sim_step_s: float, host_step_s: float, frames: int) -> list[VelocityCommand]:
    """Tracks whose capture stamps advance ``sim_step_s`` per ``host_step_s`` of host time (a
    simulator in lockstep behind a slow tracker when sim_step_s < host_step_s); the commands."""
    clock = [100.0]
    sent: list[VelocityCommand] = []
    due = [clock[0] + host_step_s * (k + 1) for k in range(frames)]
    seq = [0]

    class Source:
        def get(self, timeout: float | None = None) -> TargetTrack | None:
            limit = clock[0] + (timeout or 0.0)
            if due and due[0] <= limit:
                clock[0] = due.pop(0)
                seq[0] += 1
                return track(seq[0], 5.0 + sim_step_s * seq[0], depth=3.0)
            clock[0] = limit
            return None

    class Sink:
        def put(self, message: VelocityCommand) -> None:
            sent.append(message)

    loop = MotionLoop(MotionCore(MotionSettings()), Source(), Sink(), clock=lambda: clock[0])
    while due:
        loop.run_once()
    return sent


def test_in_lockstep_the_controller_lives_on_the_source_clock() -> None:
    """0.067 s of sim time per 0.8 s of host time (a tracker at 1.25 frames/s): no staleness
    stop between frames, and the speed builds up in sim time, as the simulated base moves."""
    slow = _paced_loop(sim_step_s=1 / 15, host_step_s=0.8, frames=40)[-60:]
    assert not any(c.reason == "stopped-stale" for c in slow), [c.reason for c in slow]
    assert slow[-1].linear > 0.3


def test_a_live_source_late_by_more_than_the_limit_still_stops() -> None:
    """A live stream (stamps advance as host time does) with 0.8 s gaps: stale between tracks."""
    live = _paced_loop(sim_step_s=0.8, host_step_s=0.8, frames=10)
    assert sum(c.reason == "stopped-stale" for c in live[-40:]) >= 20
