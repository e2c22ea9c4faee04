"""The report command on a recorder MCAP file written from a scripted run."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from lab.report.__main__ import main
from shared.codec import encode
from shared.keys import Keys
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.schemas import CameraIntrinsics, RGBDFrame
from tests.lab.report.test_report_metrics import scripted_run

KEYS = Keys("robot1")


def write_recording(path: Path) -> None:
    truth, tracks, commands, frames = scripted_run()
    writer = RecordingWriter(WriterSettings(path=path))
    intr = CameraIntrinsics(fx=144.0, fy=144.0, cx=79.5, cy=59.5, width=160, height=120)
    rows = []
    for i, (stamp, log) in enumerate(frames):
        if i % 10 == 0:
            rgb = np.full((120, 160, 3), (i * 7) % 255, dtype=np.uint8)
            frame = RGBDFrame(stamp_ns=stamp, seq=i, intrinsics=intr, rgb=rgb)
            payload = encode(frame)
        else:  # the report reads only the stamps of the frames it does not show
            payload = b"\x80"
        rows.append((log, KEYS.frames.key, payload, "rgbd_frame", stamp))
    for key, stream, kind in ((KEYS.ground_truth.key, truth, "ground_truth"), (KEYS.tracks.key, tracks, "target_track"),
                              (KEYS.cmd_vel.key, commands, "velocity_command")):
        rows += [(r.log_ns, key, encode(r.msg), kind, r.msg.stamp_ns) for r in stream]
    for log, key, payload, kind, stamp in sorted(rows, key=lambda r: r[0]):
        writer.write(key, payload, kind, log, stamp)
    writer.close()


def test_report_writes_the_folder_and_prints_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recording = tmp_path / "scripted.mcap"
    write_recording(recording)
    out = tmp_path / "report"
    assert main([str(recording), "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "| distance error median (goal <= 0.2 m) | 0.10 m |" in table
    assert "| following a non-target person (must be 0) | 0.50 s |" in table or "0.53 s" in table or "0.47 s" in table
    for name in ("metrics.md", "metrics.json", "route_map.png", "contact_sheet.png"):
        assert (out / name).stat().st_size > 100, name
    if importlib.util.find_spec("lab.tracker.indicators") is not None:  # the tracker part is optional here
        assert (out / "indicators.png").stat().st_size > 1000


def test_report_on_a_missing_file_fails_cleanly(tmp_path: Path) -> None:
    assert main([str(tmp_path / "nope.mcap"), "--out", str(tmp_path / "r")]) == 2


def test_several_recordings_get_one_folder_and_column_each(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("alpha", "beta"):
        (tmp_path / name).mkdir()
        write_recording(tmp_path / name / "run.mcap")
    out = tmp_path / "reports"
    assert main([str(tmp_path / "alpha" / "run.mcap"), str(tmp_path / "beta" / "run.mcap"), "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("| metric | alpha | beta |")
    assert (out / "alpha" / "route_map.png").is_file() and (out / "beta" / "metrics.md").is_file()
