"""The real service over Zenoh: enrol, SIGKILL, restart — the person is not forgotten."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from shared.bus import ZenohBus
from shared.settings import BusSettings
from tests.procs import ServiceProcess
from tests.services.reid.conftest import make_frame

pytestmark = pytest.mark.integration


def _feed_until(publisher, frames, inbox, timeout: float):
    """Publish the frames in a loop at ~10 fps until ``inbox`` yields a message."""
    deadline = time.monotonic() + timeout
    seq = 0
    while time.monotonic() < deadline:
        seq += 1
        publisher.put(make_frame(frames[seq % len(frames)], seq, stamp_ns=time.time_ns()))
        message = inbox.get(0.1)
        if message is not None:
            return message
    raise AssertionError(f"nothing arrived within {timeout} s")


def test_gallery_survives_sigkill_and_restart(free_port: int, tmp_path: Path,
                                              langer_frames) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    gallery_file = tmp_path / "gallery.npz"
    args = ("--connect", endpoint, "--gallery", str(gallery_file), "--enrol-samples", "5")
    with ZenohBus(BusSettings(listen=(endpoint,))) as bus:
        keys = bus.keys
        with bus.publisher(keys.frames) as frames, bus.queue(keys.target_init) as inits, \
                bus.queue(keys.gallery) as galleries:
            with ServiceProcess("services.reid", *args) as first:
                first.wait_for(r"no stored gallery", 30)
                assert frames.wait_for_subscribers(20.0)
                init = _feed_until(frames, langer_frames, inits, 30.0)
                assert init.source == "reid"
                first.wait_for(r"gallery of \w+ saved", 5)
                enrolled = galleries.get(5.0)
                assert enrolled is not None and gallery_file.exists()
                first.kill()  # SIGKILL: no clean shutdown
                assert first.process.returncode == -9
            galleries.drain()
            with ServiceProcess("services.reid", *args) as second:
                second.wait_for(rf"loaded gallery of {enrolled.person_id}", 30)
                deadline = time.monotonic() + 15.0
                again = None
                while again is None and time.monotonic() < deadline:
                    again = galleries.get(0.5)
                assert again is not None and again.person_id == enrolled.person_id
                np.testing.assert_allclose(again.embeddings, enrolled.embeddings)
                assert "enrolment started" not in second.output()
                assert second.terminate() < 5.0
