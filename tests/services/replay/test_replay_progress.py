"""Progress lines of a replay, and the read-ahead that decodes the next frames while the loop waits."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.replay.player import Progress
from services.replay.readahead import ReadAhead
from services.replay.scan import frame_total
from services.replay.service import ReplaySettings, run_replay
from shared.codec import DecodeError
from shared.keys import Keys
from shared.membus import MemoryBus
from shared.recording.mcapfile import RecordedMessage
from shared.runtime import Counters
from tests.services.camera.fixtures import make_recording

KEYS = Keys("robot1")


def test_a_line_every_n_frames_and_a_last_one_with_the_rate_and_the_waiting() -> None:
    progress = Progress(total=5, every=2, start=100.0)
    lines = [progress.frame(stamp_ns=i * 500_000_000, now=100.0 + i) for i in range(5)]
    assert lines[0] is None and lines[2] is None and lines[4] is None  # the 5th is the last line's
    assert lines[1] == "frame 2/5 (40 %) after 1.0 s, 2.0 frames/s, 0.0 s of it waiting (0%)"
    assert lines[3] is not None and lines[3].startswith("frame 4/5 (80 %) after 3.0 s")
    progress.waited_s = 2.0
    assert progress.recorded_s == 2.0
    assert progress.summary(now=105.0) == ("5 frames of a 2.0 s recording in 5.0 s, 1.0 frames/s, "
                                           "2.0 s of it waiting (40%) (2.50x its length)")
    assert Progress(total=None, every=1, start=0.0).frame(0, 1.0) == "frame 1 after 1.0 s, 1.0 frames/s, " \
        "0.0 s of it waiting (0%)"


def _slow_messages(count: int, decode_s: float, failing: int = -1) -> Iterator[RecordedMessage]:
    def build(index: int):  # type: ignore[no-untyped-def]
        time.sleep(decode_s)  # stands in for zstd + JPEG decoding, which release the GIL
        if index == failing:
            raise DecodeError("broken")
        return index

    for index in range(count):
        message = RecordedMessage("k", "rgbd_frame", index, index, index, None, lambda i=index: build(i))
        yield message


def test_read_ahead_decodes_while_the_consumer_waits(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("shared.recording.mcapread.encode_payload", lambda value: str(value).encode())
    started = time.monotonic()
    got = []
    with ReadAhead(_slow_messages(10, 0.03, failing=3), keep=lambda m: m.sequence != 5) as ahead:
        for message, payload in ahead:
            time.sleep(0.03)  # the tracker's turn
            got.append((message.sequence, payload if isinstance(payload, bytes) else "error"))
    elapsed = time.monotonic() - started
    assert got == [(0, b"0"), (1, b"1"), (2, b"2"), (3, "error"), (4, b"4"), (6, b"6"), (7, b"7"), (8, b"8"),
                   (9, b"9")]
    assert elapsed < 0.45, elapsed  # in turn it would be 9 x 0.06 + 0.03 = 0.57 s


def test_read_ahead_stops_when_closed_and_raises_a_read_error() -> None:
    def endless() -> Iterator[RecordedMessage]:
        index = 0
        while True:
            index += 1
            yield RecordedMessage("k", "x", index, index, index, b"p")

    with ReadAhead(endless(), keep=lambda m: True, depth=4) as ahead:
        assert next(iter(ahead))[1] == b"p"
    assert not ahead._thread.is_alive()

    def broken() -> Iterator[RecordedMessage]:
        yield RecordedMessage("k", "x", 1, 1, 1, b"p")
        raise OSError("disk gone")

    with pytest.raises(OSError, match="disk gone"), ReadAhead(broken(), keep=lambda m: True) as ahead:
        list(ahead)


def test_a_replay_says_how_far_it_is(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "rec.mcap"
    make_recording(path, 25, KEYS.frames.key, gap_ns=1_000_000)
    assert frame_total((path,)) == 25
    with caplog.at_level(logging.INFO, "humanfollow.replay"):
        assert run_replay(MemoryBus(), ReplaySettings(files=(path,), rate=0, wait_subscribers_s=0, progress_every=10),
                          threading.Event(), Counters()) == 0
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("replay: ")]
    assert [line.split(" after")[0] for line in lines[:2]] == ["replay: frame 10/25 (40 %)",
                                                               "replay: frame 20/25 (80 %)"]
    assert lines[2].startswith("replay: 25 frames of a 0.0 s recording in ")
