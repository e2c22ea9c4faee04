"""The bus benchmark runs end to end (two processes over Zenoh) and its figures add up."""

from __future__ import annotations

import sys

import pytest

from lab.bus import bench

pytestmark = pytest.mark.integration


def test_bench_run_measures_every_frame_and_its_stages() -> None:
    result = bench.run(frames=20, rate=30.0, compress=False, shm_pool_bytes=bench.SHM_POOL_BYTES)
    assert result["received"] == 20  # reliable put, a reader that keeps up: nothing dropped
    assert result["bytes"] > 640 * 480 * 5  # raw RGB + uint16 depth
    stages = result["stages"]
    median = result["median_ms"]
    # latency runs from the start of put to the end of decode, so it covers put and decode ...
    assert stages["put"][0] < median and stages["decode"][0] < median
    # ... and the latency from the stamp also counts building the message: never less
    assert result["from_stamp_ms"][0] >= median
    assert 0.0 < median <= result["p99_ms"] <= result["max_ms"] < 1000.0


def test_bench_main_prints_both_tables(capsys: pytest.CaptureFixture[str]) -> None:
    interval = sys.getswitchinterval()
    try:
        assert bench.main(["--frames", "10"]) == 0
    finally:
        sys.setswitchinterval(interval)  # main() sets the services' interval for the whole process
    out = capsys.readouterr().out
    assert "| raw | 10/10 |" in out and "| compressed (JPEG + zstd) | 10/10 |" in out
    assert "encode median/p99 ms" in out
    assert "| raw frame | back to back ms | after a 33 ms sleep ms |" in out


def test_wake_cost_times_encode_and_decode_both_ways() -> None:
    costs = bench.wake_cost(rate=200.0, repeats=5)
    assert set(costs) == {"encode", "decode"}
    for warm, cold in costs.values():
        assert 0.0 < warm < 50.0 and 0.0 < cold < 50.0
