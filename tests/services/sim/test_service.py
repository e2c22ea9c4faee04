"""The bus adapter through shared.membus.MemoryBus: topics, closed loop, lockstep, bad input."""

from __future__ import annotations

import threading
import time

import pytest

from services.sim.service import SimServiceSettings, run
from shared.membus import MemoryBus
from shared.runtime import Counters
from shared.schemas import Box, GroundTruth, RGBDFrame, RobotPose, TargetTrack, VelocityCommand
from tests.services.sim.sim_studio import LOW_RES


def _collect(bus: MemoryBus):
    got: dict[str, list] = {"frames": [], "truth": [], "odom": [], "slam": []}
    closers = [bus.subscribe(bus.keys.frames, got["frames"].append),
               bus.subscribe(bus.keys.ground_truth, got["truth"].append),
               bus.subscribe(bus.keys.odometry, got["odom"].append),
               bus.subscribe(bus.keys.slam_pose, got["slam"].append)]
    return got, closers


def test_publishes_every_topic_each_frame() -> None:
    bus = MemoryBus()
    got, closers = _collect(bus)
    counters = Counters()
    settings = SimServiceSettings(scenario="turn_and_fast", pacing="fast", duration_s=5 / 30)
    assert run(bus, settings, threading.Event(), counters) == 5
    for closer in closers:
        closer.close()
    assert [f.seq for f in got["frames"]] == [0, 1, 2, 3, 4]
    assert all(isinstance(f, RGBDFrame) and f.depth is not None for f in got["frames"])
    assert [t.frame_seq for t in got["truth"]] == [0, 1, 2, 3, 4]
    assert all(isinstance(t, GroundTruth) for t in got["truth"])
    assert {p.source for p in got["odom"]} == {"odometry"} and {p.source for p in got["slam"]} == {"slam"}
    assert counters.frames_out == 5


def test_closed_loop_velocity_commands_move_the_robot_and_garbage_is_rejected() -> None:
    bus = MemoryBus()
    got, closers = _collect(bus)
    commands = bus.publisher(bus.keys.cmd_vel)

    def drive(frame: RGBDFrame) -> None:   # a controller answering every frame
        bus.put_raw(bus.keys.cmd_vel.key, b"\x00not msgpack")
        commands.put(VelocityCommand(stamp_ns=frame.stamp_ns, seq=frame.seq, linear=0.5, angular=0.0,
                                     reason="following"))

    with bus.subscribe(bus.keys.frames, drive):
        settings = SimServiceSettings(scenario="turn_and_fast", pacing="fast", duration_s=2.0)
        run(bus, settings, threading.Event())
    odom: list[RobotPose] = got["odom"]
    truth_robot = got["truth"][-1].robot
    # 59 steps of 1/30 s: 0.5 s ramp at 1 m/s^2 (0.125 m), then 0.5 m/s; start x = 0.
    assert truth_robot.x == pytest.approx(0.125 + 0.5 * (59 / 30 - 0.5), rel=0.01)
    assert odom[-1].x == pytest.approx(truth_robot.x * 1.01, rel=1e-3)   # wheel scale error 1 %
    assert bus.rejected == 60                                            # garbage counted, ignored


def test_without_commands_the_robot_stays_put() -> None:
    bus = MemoryBus()
    got, _ = _collect(bus)
    run(bus, SimServiceSettings(scenario="turn_and_fast", pacing="fast", duration_s=0.5), threading.Event())
    assert got["odom"][-1].x == 0.0 and got["truth"][-1].robot.x == 0.0


def test_open_loop_ignores_commands_and_follows_truth() -> None:
    bus = MemoryBus()
    got, _ = _collect(bus)
    run(bus, SimServiceSettings(scenario="turn_and_fast", pacing="fast", duration_s=4.0, open_loop=True, sim=LOW_RES),
        threading.Event())
    assert got["truth"][-1].robot.x > 0.1     # the truth follower went after the target


def test_lockstep_waits_for_each_track() -> None:
    bus = MemoryBus()
    tracks = bus.publisher(bus.keys.tracks)
    seen: list[int] = []

    def tracker(frame: RGBDFrame) -> None:
        seen.append(frame.seq)
        tracks.put(TargetTrack(stamp_ns=frame.stamp_ns, seq=frame.seq, frame_seq=frame.seq, track_id=0,
                               box=Box(x=1, y=1, w=5, h=5), center=(3.5, 3.5), depth_m=2.0, psr=10.0,
                               psr_aver=10.0, pl=0, learned=True, latency_ms=1.0))

    with bus.subscribe(bus.keys.frames, tracker):
        settings = SimServiceSettings(scenario="short_disappearance", pacing="lockstep", duration_s=4 / 30,
                                      lockstep_timeout_s=0.5, lockstep_command_wait_s=0.0)
        assert run(bus, settings, threading.Event()) == 4
    assert seen == [0, 1, 2, 3]


def test_lockstep_goes_on_after_timeout_and_stop_event_ends_run() -> None:
    bus = MemoryBus()
    settings = SimServiceSettings(scenario="short_disappearance", pacing="lockstep", duration_s=3 / 30,
                                  lockstep_timeout_s=30.0, lockstep_startup_wait_s=0.05, lockstep_command_wait_s=0.0)
    started = time.monotonic()
    assert run(bus, settings, threading.Event()) == 3     # no tracker yet: each frame waits 50 ms, then on
    assert time.monotonic() - started < 15.0               # (not 3 x 30 s)
    stop = threading.Event()
    stop.set()
    assert run(bus, SimServiceSettings(scenario="short_disappearance", pacing="fast"), stop) == 0


def test_contact_sheet_and_video_are_written(tmp_path) -> None:
    bus = MemoryBus()
    sheet, video = tmp_path / "sheet.png", tmp_path / "run.mp4"
    settings = SimServiceSettings(scenario="distractor", pacing="fast", duration_s=1.1, contact_sheet=sheet,
                                  video=video)
    run(bus, settings, threading.Event())
    import cv2

    image = cv2.imread(str(sheet))
    assert image is not None and image.shape[0] > 100
    capture = cv2.VideoCapture(str(video))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 33
