"""The tracker as a real process over a real Zenoh session (TCP on 127.0.0.1).

The test publishes a synthetic recording (plus two malformed payloads) on the frames key and
receives TargetTracks: every valid frame must come back as a track or be counted as dropped in
the service's Health, the malformed ones are counted as rejected, and the service keeps going.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from shared.bus import ZenohBus
from shared.codec import encode
from shared.schemas import CameraIntrinsics, Health, RGBDFrame, TargetTrack
from shared.settings import BusSettings, free_tcp_port
from tests.services.tracker.synthetic import HEIGHT, WIDTH, scene, target_box

ROOT = Path(__file__).resolve().parents[3]
FRAMES = 40
INTRINSICS = CameraIntrinsics(fx=300.0, fy=300.0, cx=WIDTH / 2, cy=HEIGHT / 2, width=WIDTH, height=HEIGHT)


def _wrong_shape_frame() -> bytes:
    frame = RGBDFrame.model_construct(
        stamp_ns=0, seq=999, schema_version=1, type="rgbd_frame", frame_id="camera",
        intrinsics=INTRINSICS, rgb=np.zeros((HEIGHT, WIDTH), np.uint8), depth=None)
    return encode(frame)


MALFORMED = {10: b"\xc1garbage", 20: _wrong_shape_frame()}



def wait_for(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


@pytest.mark.integration
def test_tracker_process_over_zenoh() -> None:
    port = free_tcp_port()
    robot = f"itest{os.getpid()}"
    x, y, w, h = target_box(0)
    service = subprocess.Popen(
        [sys.executable, "-m", "services.tracker", "--init-box", f"{x},{y},{w},{h}",
         "--robot-id", robot, "--listen", f"tcp/127.0.0.1:{port}", "--log-level", "INFO"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    tracks: list[TargetTrack] = []
    healths: list[Health] = []
    lock = threading.Lock()

    def keep(store: list):
        def add(message) -> None:
            with lock:
                store.append(message)
        return add

    try:
        settings = BusSettings(robot_id=robot, connect=(f"tcp/127.0.0.1:{port}",))
        alive = threading.Event()
        bus = None
        for _ in range(50):  # the service may not be listening yet
            try:
                bus = ZenohBus(settings)
                break
            except RuntimeError:
                time.sleep(0.2)
        assert bus is not None, "could not connect to the tracker's endpoint"
        with bus, bus.watch_alive(lambda name, up: up and name == "tracker" and alive.set()), \
                bus.subscribe(bus.keys.tracks, keep(tracks)), \
                bus.subscribe(bus.keys.health("tracker"), keep(healths)), \
                bus.publisher(bus.keys.frames) as frames:
            assert alive.wait(60.0), "tracker never declared its liveliness token"
            assert frames.wait_for_subscribers(10.0)

            def frame(index: int) -> RGBDFrame:
                return RGBDFrame(stamp_ns=index * 33_333_333, seq=index, intrinsics=INTRINSICS,
                                 rgb=scene(index))

            def last_health() -> Health | None:
                with lock:
                    return healths[-1] if healths else None

            assert wait_for(lambda: last_health() is not None, 10.0), "no Health from the tracker"
            for index in range(FRAMES):
                frames.put(frame(index))
                time.sleep(0.05)
                if index in MALFORMED:  # not msgpack; a frame whose rgb is not H x W x 3
                    before = last_health()
                    bus.put_raw(bus.keys.frames.key, MALFORMED[index])
                    # wait until the service has read it (Health every second) before going on
                    assert wait_for(lambda seen=before: (last_health() or seen).rejected > seen.rejected, 10.0)
            # the last frames may be lost on the way like any other: send more until one arrives,
            # so every frame before it is accounted for by a track or a counted gap
            index = FRAMES
            while index < FRAMES + 100 and not wait_for(lambda: any(t.frame_seq >= FRAMES for t in tracks), 0.3):
                frames.put(frame(index))
                index += 1

            def settled() -> bool:
                health = last_health()
                with lock:
                    newest = max(t.frame_seq for t in tracks)
                    return (health is not None and health.frames_out == len(tracks)
                            and health.frames_out + health.dropped == newest + 1)

            assert wait_for(settled, 30.0), f"service did not account for all frames: {healths[-1:]}"
            assert service.poll() is None, "the service stopped"
            with lock:
                health = healths[-1]
                got = list(tracks)
    finally:
        if service.poll() is None:
            service.send_signal(signal.SIGTERM)
        try:
            out, _ = service.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            service.kill()
            out, _ = service.communicate()
    assert service.returncode == 0, out[-3000:]
    # every frame up to the newest is a track or counted as dropped (overwritten or lost on the way)
    newest = max(t.frame_seq for t in got)
    assert len(got) + health.dropped == newest + 1, (len(got), health)
    # a frame read and not answered: the init frame's, when the initialisation made its track stale
    not_sent = out.count("s old after the initialisation; the newest frame is tracked next")
    assert health.rejected == len(MALFORMED) and health.frames_in == len(got) + not_sent, (not_sent, health)
    assert len(got) >= 5  # drops are legitimate on a loaded machine; they are counted above
    seqs = [t.frame_seq for t in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)  # never a stale or repeated frame
    ious = [_iou(t, target_box(t.frame_seq)) for t in got]
    assert np.mean(ious) > 0.5, ious
    assert all(t.latency_ms > 0 for t in got[1:])


def _iou(track: TargetTrack, truth: tuple[float, float, float, float]) -> float:
    from lab.tracker.longterm import iou
    return iou((track.box.x, track.box.y, track.box.w, track.box.h), truth)
