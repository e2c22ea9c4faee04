"""Camera, recorder and replay as real processes over Zenoh on 127.0.0.1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from shared.bus import ZenohBus
from shared.codec import encode
from shared.recording.mcapfile import RecordingReader
from shared.schemas import Box, TargetTrack
from shared.settings import BusSettings
from tests.procs import ServiceProcess
from tests.services.camera.fixtures import frame_message, make_otb, make_recording

pytestmark = pytest.mark.integration


def _settings(endpoint: str) -> BusSettings:
    """The test's own session: listens for the services, and (like them) waits rather than drops."""
    return BusSettings(listen=(endpoint,))


class Capture:
    """Raw (key, payload, arrival time) of everything matching a key expression."""

    def __init__(self) -> None:
        self.items: list[tuple[str, bytes, float]] = []
        self.lock = threading.Lock()

    def __call__(self, key: str, payload: bytes, _kind: str | None) -> None:
        with self.lock:
            self.items.append((key, payload, time.monotonic()))

    def wait_count(self, count: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while len(self.items) < count and time.monotonic() < deadline:
            time.sleep(0.02)


def _exit_code(proc: ServiceProcess, timeout: float) -> int:
    try:
        return proc.process.wait(timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{' '.join(proc.command)} did not finish:\n{proc.output()}") from None


def test_record_then_replay_is_byte_exact_in_order_with_original_timing(tmp_path, free_port) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    dataset = make_otb(tmp_path / "Seq", frames=40)
    recording = tmp_path / "rec.mcap"
    camera_keys = "humanfollow/robot1/camera/**"
    with ZenohBus(_settings(endpoint)) as bus:
        published = Capture()
        with ServiceProcess("services.recorder", "--codec", "raw", "--out", str(recording), "--keys", camera_keys,
                            "--connect", endpoint) as recorder:
            recorder.wait_for(r"recording humanfollow", 20)
            time.sleep(0.5)  # let the recorder's subscription reach every peer
            with bus.subscribe_raw(camera_keys, published):
                with ServiceProcess("services.camera", "--source", f"otb:{dataset}", "--rate", "30",
                                    "--connect", endpoint) as camera:
                    assert _exit_code(camera, 60) == 0, camera.output()
                published.wait_count(81, 5)
            time.sleep(0.5)
            assert recorder.terminate() < 5.0 and recorder.process.returncode == 0, recorder.output()
        data_keys = {bus.keys.frames.key, bus.keys.ground_truth.key}
        sent = [(k, p) for k, p, _ in published.items if k in data_keys]
        assert len(sent) == 80  # 40 frames + 40 ground truths (+ the camera's health)
        reader = RecordingReader(recording)
        recorded = list(reader)
        assert reader.complete and not reader.damage
        assert [(m.key, m.payload) for m in recorded if m.key in data_keys] == sent

        replayed = Capture()
        with bus.subscribe_raw(camera_keys, replayed):
            with ServiceProcess("services.replay", str(recording), "--connect", endpoint) as replay:
                assert _exit_code(replay, 60) == 0, replay.output()
            replayed.wait_count(len(recorded), 5)
    assert [(k, p) for k, p, _ in replayed.items] == [(m.key, m.payload) for m in recorded]
    frame_key = "humanfollow/robot1/camera/frame"
    recorded_gaps = np.diff([m.log_time_ns / 1e9 for m in recorded if m.key == frame_key])
    replayed_gaps = np.diff([t for k, _, t in replayed.items if k == frame_key])
    assert abs(np.median(recorded_gaps) - 1 / 30) < 0.01
    assert np.median(np.abs(replayed_gaps - recorded_gaps)) < 0.005


def _track(frame_seq: int) -> TargetTrack:
    return TargetTrack(stamp_ns=time.time_ns(), seq=frame_seq, frame_seq=frame_seq, track_id=0,
                       box=Box(x=1, y=1, w=2, h=2), center=(2.0, 2.0), depth_m=-1.0, psr=10.0, psr_aver=10.0,
                       pl=0, learned=True, latency_ms=1.0)


def test_lockstep_delivers_all_300_frames_in_order_on_a_loaded_machine(tmp_path, free_port) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    recording = tmp_path / "rec.mcap"
    with ZenohBus(_settings(endpoint)) as bus:
        make_recording(recording, 300, bus.keys.frames.key, gap_ns=1_000_000)  # 1 ms apart: faster than we consume
        seen: list[int] = []
        stop = threading.Event()

        def consumer() -> None:
            with bus.latest(bus.keys.frames) as frames, bus.publisher(bus.keys.tracks) as tracks:
                ready.set()
                while not stop.is_set():
                    frame = frames.get(timeout=0.1)
                    if frame is None:
                        continue
                    if not seen:
                        tracks.wait_for_subscribers(5.0)
                    seen.append(frame.seq)
                    time.sleep(0.004)  # a little tracking work
                    tracks.put(_track(frame.seq))

        ready = threading.Event()
        worker = threading.Thread(target=consumer, daemon=True)
        worker.start()
        ready.wait(5)
        burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
        try:
            with ServiceProcess("services.replay", str(recording), "--lockstep", "--lockstep-timeout-s", "10",
                                "--connect", endpoint) as replay:
                code = _exit_code(replay, 240)
        finally:
            for burner in burners:
                burner.kill()
                burner.wait()
            stop.set()
            worker.join(5)
    assert code == 0, replay.output()
    assert seen == list(range(300))
    assert "timed out" not in replay.output()


@pytest.mark.parametrize("damage", ["image", "recording"])
def test_damaged_input_camera_publishes_what_it_could_and_exits_non_zero(tmp_path, free_port, damage) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    if damage == "image":
        root = make_otb(tmp_path / "Seq", frames=6)
        broken = root / "img" / "0004.jpg"
        broken.write_bytes(broken.read_bytes()[:150])
        source, expected, names = f"otb:{root}", 3, ("0004.jpg", "frame 3")
    else:
        path = tmp_path / "rec.mcap"
        payloads = make_recording(path, 6, "humanfollow/robot1/camera/frame", chunk_size=4096)
        data = path.read_bytes()
        path.write_bytes(data[: data.rindex(payloads[4]) + 100])  # torn inside frame 4's chunk
        source, expected, names = f"replay:{path}", 4, ("rec.mcap", "frame 4")
    with ZenohBus(_settings(endpoint)) as bus, bus.queue(bus.keys.frames) as frames:
        with ServiceProcess("services.camera", "--source", source, "--rate", "0", "--connect", endpoint) as camera:
            assert _exit_code(camera, 60) == 1
        time.sleep(0.3)
        got = frames.drain()
    output = camera.output()
    errors = [line for line in output.splitlines() if " ERROR " in line]
    assert [f.seq for f in got] == list(range(expected))
    assert len(errors) == 1 and all(name in errors[0] for name in names), output
    assert "Traceback" not in output


def test_sigkilled_recorder_keeps_everything_but_the_last_moments(tmp_path, free_port) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    recording = tmp_path / "rec.mcap"
    payloads = [encode(frame_message(i, 160, 120)) for i in range(300)]
    with ZenohBus(_settings(endpoint)) as bus:
        recorder = ServiceProcess("services.recorder", "--codec", "raw", "--out", str(recording), "--keys",
                                  bus.keys.frames.key, "--connect", endpoint)
        killed_at: list[float] = []
        try:
            recorder.wait_for(r"recording humanfollow", 20)
            sent_at: list[float] = []
            with bus.publisher(bus.keys.frames) as publisher:
                assert publisher.wait_for_subscribers(10)
                for payload in payloads:
                    bus.put_raw(bus.keys.frames.key, payload)
                    sent_at.append(time.monotonic())
                    time.sleep(0.005)
                    if len(sent_at) == len(payloads):
                        killed_at.append(time.monotonic())
                        os.kill(recorder.process.pid, signal.SIGKILL)
                        break
        finally:
            if recorder.process.poll() is None and not killed_at:
                recorder.kill()  # the test failed before its SIGKILL: do not leave the process behind
            recorder.process.wait(10)
    reader = RecordingReader(recording)
    got = [m.payload for m in reader]
    assert not reader.complete and len(reader.damage) == 1  # no footer: killed
    assert got == payloads[: len(got)]  # a complete, ordered prefix; nothing garbled
    safely_sent = sum(1 for t in sent_at if t < killed_at[0] - 0.3)  # flushed at least every 50 ms
    assert len(got) >= safely_sent, (len(got), safely_sent)
