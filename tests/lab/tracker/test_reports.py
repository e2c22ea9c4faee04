"""Indicators PNG + PL changes, recordings (MCAP as the recorder writes them, JSONL), VOT-LT."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lab.tracker.indicators import describe, pl_changes
from lab.tracker.indicators import main as indicators_main
from lab.tracker.longterm import (
    iou,
    longterm_scores,
    overlaps,
    pl_confidence,
    psr_confidence,
    read_groundtruth,
    scores_from_recording,
)
from lab.tracker.longterm import main as longterm_main
from lab.tracker.results_io import read_messages, write_jsonl
from shared.codec import encode
from shared.keys import Keys
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.schemas import Box, GroundTruth, TargetTrack

PLS = [0] * 5 + [1] * 4 + [2] * 3 + [0] * 4


BOX = Box(x=10.0, y=10.0, w=20.0, h=40.0)


def track(i: int, pl: int, track_id: int = 0, box: Box = BOX) -> TargetTrack:
    return TargetTrack(stamp_ns=i * 100_000_000, seq=i, frame_seq=i, track_id=track_id, box=box,
                       center=box.center, depth_m=2.0 if pl == 0 else -1.0, psr=8.0 - 3 * pl,
                       psr_aver=8.0, pl=pl, learned=pl == 0, latency_ms=5.0)


def tracks() -> list[TargetTrack]:
    return [track(i, pl, track_id=0 if i < 12 else 1) for i, pl in enumerate(PLS)]


def test_pl_changes_listed() -> None:
    changes = pl_changes(tracks())
    assert [(c.frame_seq, c.before, c.after) for c in changes] == [(5, 0, 1), (9, 1, 2), (12, 2, 0)]
    assert changes[0].time_s == pytest.approx(0.5)
    assert changes[2].track_id == 1
    assert "frame 9 (t=0.90 s, track 0): PL 1 -> 2" in describe(changes)
    assert describe([]) == "PL never changed"


def write_mcap(path: Path, messages) -> None:
    keys = Keys("robot1")
    writer = RecordingWriter(WriterSettings(path=path))
    for message in messages:
        key = keys.tracks.key if isinstance(message, TargetTrack) else keys.ground_truth.key
        writer.write(key, encode(message), message.type, message.stamp_ns, message.stamp_ns)
    writer.write(keys.tracks.key, b"\xc1 not msgpack", "target_track", 1, 1)  # skipped, logged
    writer.close()


def test_recording_roundtrip_mcap_and_jsonl(tmp_path: Path) -> None:
    truth = [GroundTruth(stamp_ns=0, seq=0, frame_seq=0, target_box=None, visible_fraction=0.0)]
    write_mcap(tmp_path / "rec.mcap", tracks() + truth)
    assert read_messages(tmp_path / "rec.mcap", TargetTrack) == tracks()
    assert read_messages(tmp_path / "rec.mcap", GroundTruth) == truth
    assert write_jsonl(tmp_path / "rec.jsonl", tracks() + truth) == len(PLS) + 1
    assert read_messages(tmp_path / "rec.jsonl", TargetTrack) == tracks()
    with pytest.raises(ValueError):
        read_messages(tmp_path / "rec.txt", TargetTrack)


def test_indicators_cli_writes_png_and_prints_changes(tmp_path: Path, capsys) -> None:
    write_mcap(tmp_path / "rec.mcap", tracks())
    assert indicators_main([str(tmp_path / "rec.mcap"), "--out", str(tmp_path / "fig.png")]) == 0
    png = (tmp_path / "fig.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    out = capsys.readouterr().out
    assert "PL 0 -> 1" in out and "PL 1 -> 2" in out and "PL 2 -> 0" in out
    assert indicators_main([str(tmp_path / "missing.mcap"), "--out", str(tmp_path / "x.png")]) == 1


# --- VOT long-term measures -----------------------------------------------------------------------
def test_longterm_hand_computed() -> None:
    overlap = np.array([0.8, 0.6, 0.0, 0.0, 0.4])
    confidence = np.array([1.0, 1.0, 0.5, 0.0, 1.0])
    visible = np.array([True, True, True, False, True])
    # tau = 1:   Pr = 1.8/3 = 0.6, Re = 1.8/4 = 0.45, F = 2*.6*.45/1.05 = 0.514285...
    # tau = 0.5: Pr = 1.8/4 = 0.45, Re = 0.45, F = 0.45;  tau = 0: Pr = 0.36, Re = 0.45 -> 0.4
    s = longterm_scores(overlap, confidence, visible)
    assert s.f_score == pytest.approx(2 * 0.6 * 0.45 / 1.05)
    assert (s.precision, s.recall, s.threshold) == pytest.approx((0.6, 0.45, 1.0))
    assert s.visible_frames == 4 and s.frames == 5


def test_longterm_perfect_tracker_that_reports_absence() -> None:
    overlap = np.array([1.0, 1.0, 0.0, 0.0])
    visible = np.array([True, True, False, False])
    s = longterm_scores(overlap, pl_confidence([0, 0, 2, 2]), visible)
    assert s.f_score == pytest.approx(1.0)
    # the same boxes claimed with full confidence through the absence lose precision
    assert longterm_scores(overlap, pl_confidence([0, 0, 0, 0]), visible).precision == pytest.approx(0.5)


def test_longterm_degenerate_inputs() -> None:
    assert longterm_scores(np.zeros(0), np.zeros(0), np.zeros(0, bool)).f_score == 0.0
    assert longterm_scores(np.zeros(3), np.ones(3), np.zeros(3, bool)).f_score == 0.0
    with pytest.raises(ValueError):
        longterm_scores(np.zeros(3), np.ones(2), np.ones(3, bool))


def test_confidences_and_overlaps() -> None:
    assert list(pl_confidence([0, 1, 2])) == [1.0, 0.5, 0.0]
    assert list(psr_confidence([4.0, 2.0], [8.0, 0.0])) == [0.5, 0.0]
    assert iou((0, 0, 10, 10), (5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert list(overlaps([(0, 0, 10, 10), None, (0, 0, 1, 1)], [(0, 0, 10, 10), (0, 0, 1, 1), None])) == [1, 0, 0]


def test_read_groundtruth_ptb_and_otb_layouts(tmp_path: Path) -> None:
    (tmp_path / "ptb.txt").write_text("11,21,31,61,0\nNaN,NaN,NaN,NaN,1\n\n11,21,11,21,0\n")
    assert read_groundtruth(tmp_path / "ptb.txt", "xyxy") == [(10.0, 20.0, 20.0, 40.0), None, None, None]
    (tmp_path / "otb.txt").write_text("111\t98\t25\t101\n1 2 3 4\n")
    assert read_groundtruth(tmp_path / "otb.txt", "xywh") == [(110.0, 97.0, 25.0, 101.0), (0.0, 1.0, 3.0, 4.0)]


def test_scores_from_simulator_recording(tmp_path: Path, capsys) -> None:
    truth = [GroundTruth(stamp_ns=i, seq=i, frame_seq=i, visible_fraction=1.0 if pl == 0 else 0.0,
                         target_box=Box(x=10.0, y=10.0, w=20.0, h=40.0) if pl == 0 else None)
             for i, pl in enumerate(PLS)]
    write_mcap(tmp_path / "sim.mcap", tracks() + truth)
    scores = scores_from_recording(tmp_path / "sim.mcap")
    assert scores.f_score == pytest.approx(1.0) and scores.visible_frames == 9
    by_psr = scores_from_recording(tmp_path / "sim.mcap", confidence="psr")
    assert by_psr.f_score == pytest.approx(1.0)
    assert longterm_main([str(tmp_path / "sim.mcap")]) == 0
    assert "F 1.000" in capsys.readouterr().out
