"""The shape of ``./run demo``'s output: a line per scenario, the disk use, the table last.

The launches and the report are replaced by stand-ins that write files the way they would, so
this runs in milliseconds and never starts the simulator.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from deploy import demo
from deploy.demo_output import (
    ScenarioOutcome,
    disk_use,
    human_bytes,
    progress_line,
    restarted_services,
    summary_lines,
)

TABLE = "| metric | a | b |\n|---|---|---|\n| duration | 1.0 s | 2.0 s |\n"
PROGRESS = re.compile(r"^\[(\d)/(\d)\] (\w+)  \d+\.\d s  exit 0  recording \d+(\.\d)? (B|kB|MB|GB)"
                      r"  log \S+services\.log$")


def outcome(name: str, size: int | None = 2_500_000, code: int | None = 0) -> ScenarioOutcome:
    return ScenarioOutcome(scenario=name, seconds=61.25, exit_code=code, recording_bytes=size,
                           log=Path("reports") / name / "services.log")


def test_human_bytes() -> None:
    assert [human_bytes(n) for n in (0, 999, 1000, 2_500_000, 6_000_000_000, 12_345_000_000_000)] == \
        ["0 B", "999 B", "1.0 kB", "2.5 MB", "6.0 GB", "12345.0 GB"]


def test_progress_line_names_scenario_time_exit_code_size_and_log() -> None:
    assert progress_line(outcome("distractor"), 2, 5) == \
        "[2/5] distractor  61.2 s  exit 0  recording 2.5 MB  log reports/distractor/services.log"
    failed = progress_line(outcome("x", size=None, code=None), 1, 1)
    assert "timed out" in failed and "no recording" in failed
    live = progress_line(outcome("x").model_copy(update={"log": None}), 1, 1)
    assert "log" not in live


def test_restarts_in_the_log_are_named_on_the_progress_line() -> None:
    log = ("[launcher] WARNING sim hangs (no Health for 1.5 s): SIGKILL and restart\n"
           "[launcher] WARNING sim was killed by SIGKILL after 71.4 s; restarting in 0.0 s (failure 1 of 5)\n"
           "[tracker]  INFO restarting in my head\n"
           "[launcher] WARNING recorder exited with code 1 after 3.0 s; restarting in 0.5 s (failure 1 of 5)\n")
    assert restarted_services(log) == ("sim", "recorder")
    line = progress_line(outcome("a").model_copy(update={"restarts": ("sim", "recorder")}), 1, 1)
    assert "recording 2.5 MB  RESTARTED sim, recorder  log " in line


def test_summary_states_disk_use_then_ends_with_the_table() -> None:
    lines = summary_lines([outcome("a"), outcome("b")], 6_000_000_000, Path("reports"), TABLE)
    assert "6.0 GB" in lines[0] and "reports/" in lines[0] and "recordings 5.0 MB" in lines[0]
    assert lines[1:] == TABLE.rstrip("\n").splitlines() and "./run clean" in lines[0]
    assert "./run clean" not in summary_lines([outcome("a")], 1, Path("/x"), TABLE, cleanable=False)[0]


def test_disk_use_counts_files_of_folders_and_files(tmp_path: Path) -> None:
    (tmp_path / "a" / "deep").mkdir(parents=True)
    (tmp_path / "a" / "deep" / "x").write_bytes(b"1" * 100)
    (tmp_path / "b").write_bytes(b"1" * 20)
    assert disk_use([tmp_path / "a", tmp_path / "b", tmp_path / "missing"]) == 120


def test_run_demo_prints_one_line_per_scenario_then_disk_use_then_table_last(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    settings = demo.DemoSettings(scenarios=("a", "b"), report_dir=tmp_path, seeds=(1,), port=None,
                                 pacing="lockstep", launcher_timeout_s=10)

    def fake_scenario(settings: demo.DemoSettings, scenario: str, seed: int, name: str) \
            -> tuple[ScenarioOutcome, Path]:
        folder = settings.report_dir / name
        folder.mkdir()
        (folder / "recording.mcap").write_bytes(b"r" * 1500)
        (folder / "services.log").write_text("[tracker] many lines the terminal must not see\n")
        return outcome(scenario, size=1500).model_copy(update={"log": folder / "services.log"}), \
            folder / "recording.mcap"

    monkeypatch.setattr(demo, "run_scenario", fake_scenario)
    monkeypatch.setattr(demo, "build_reports", lambda settings, recordings: (0, TABLE))
    assert demo.run_demo(settings) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [PROGRESS.match(line).group(3) for line in lines[:2]] == ["a", "b"]  # type: ignore[union-attr]
    assert re.search(r"this run wrote 3\.\d kB in .+ \(recordings 3\.0 kB\)", lines[2])
    assert lines[3:] == TABLE.rstrip("\n").splitlines()
    assert not any("tracker" in line for line in lines)


def test_a_failed_scenario_stops_the_demo_and_shows_the_end_of_its_log(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    settings = demo.DemoSettings(scenarios=("a", "b"), report_dir=tmp_path, seeds=(1,), port=None,
                                 pacing="lockstep", launcher_timeout_s=10)
    log = tmp_path / "services.log"
    log.write_text("".join(f"line {i}\n" for i in range(40)) + "ERROR tracker crashed\n")
    monkeypatch.setattr(demo, "run_scenario",
                        lambda settings, scenario, seed, name: (
                            outcome(name, None, 1).model_copy(update={"log": log}), tmp_path / "none.mcap"))
    monkeypatch.setattr(demo, "build_reports", lambda *_: pytest.fail("no report after a failure"))
    assert demo.run_demo(settings) == 1
    out = capsys.readouterr().out
    assert len(out.splitlines()) == 1 and "exit 1" in out
    assert "ended with exit code 1" in caplog.text and "ERROR tracker crashed" in caplog.text
    assert "line 0\n" not in caplog.text


def test_show_logs_flag_and_the_existing_flags_parse(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[demo.DemoSettings] = []
    monkeypatch.setattr(demo, "run_demo", lambda settings: seen.append(settings) or 0)
    assert demo.main(["--scenario", "distractor", "--view", "--show-logs", "--pacing", "realtime",
                      "--seed", "3", "--timeout", "50", "--report", "out"]) == 0
    assert seen[0].show_logs and seen[0].view and seen[0].log_file("distractor") is None
    assert demo.main([]) == 0
    assert not seen[1].show_logs and seen[1].log_file("a") == Path("reports/a/services.log")
    assert seen[1].seeds == (1,) and seen[1].jobs == 1 and seen[1].runs()[0] == (seen[1].scenarios[0], 1,
                                                                                 seen[1].scenarios[0])


def test_all_scenarios_several_seeds_and_jobs(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.sim.scenarios import ALL_SCENARIOS

    seen: list[demo.DemoSettings] = []
    monkeypatch.setattr(demo, "run_demo", lambda settings: seen.append(settings) or 0)
    assert demo.main(["--scenario", "all", "--seed", "1", "--seed", "2", "--jobs", "2"]) == 0
    runs = seen[0].runs()
    assert len(runs) == 2 * len(ALL_SCENARIOS) and seen[0].jobs == 2
    assert runs[:2] == [(sorted(ALL_SCENARIOS)[0], 1, f"{sorted(ALL_SCENARIOS)[0]}-seed1"),
                        (sorted(ALL_SCENARIOS)[0], 2, f"{sorted(ALL_SCENARIOS)[0]}-seed2")]


@pytest.mark.parametrize("flags", [["--pacing", "realtime"], ["--port", "7447"], ["--view"], ["--show-logs"]])
def test_jobs_refuse_what_would_make_runs_disturb_each_other(
        flags: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        demo.main(["--jobs", "2", *flags])
    assert exit_.value.code == 2 and "--jobs > 1 needs lockstep" in capsys.readouterr().err


def test_runs_at_a_time_are_printed_as_they_finish_and_reported_in_order(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import threading
    import time

    settings = demo.DemoSettings(scenarios=("a", "b", "c"), report_dir=tmp_path, seeds=(1, 2), port=None,
                                 pacing="lockstep", launcher_timeout_s=10, jobs=2)
    lock, running, most = threading.Lock(), [0], [0]

    def fake_scenario(settings: demo.DemoSettings, scenario: str, seed: int, name: str) \
            -> tuple[ScenarioOutcome, Path]:
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        time.sleep(0.05 if name != "a-seed1" else 0.6)  # the first run finishes last
        with lock:
            running[0] -= 1
        (settings.report_dir / name).mkdir()
        (settings.report_dir / name / "recording.mcap").write_bytes(b"r")
        return outcome(name, size=1), settings.report_dir / name / "recording.mcap"

    asked: list[list[Path]] = []
    monkeypatch.setattr(demo, "run_scenario", fake_scenario)
    monkeypatch.setattr(demo, "build_reports", lambda settings, recordings: (asked.append(recordings), (0, TABLE))[1])
    assert demo.run_demo(settings) == 0
    assert most[0] == 2
    assert [r.parent.name for r in asked[0]] == ["a-seed1", "a-seed2", "b-seed1", "b-seed2", "c-seed1", "c-seed2"]
    assert capsys.readouterr().out.splitlines()[5].split()[1] == "a-seed1"  # printed as it finished


def test_a_launch_that_overruns_is_stopped_with_sigterm_and_reported_as_timed_out(tmp_path: Path) -> None:
    import sys

    script = ("import signal, sys, time\n"
              "signal.signal(signal.SIGTERM, lambda *_: (print('stopping everything', flush=True), sys.exit(0)))\n"
              "print('up', flush=True)\n"
              "time.sleep(60)\n")
    log = tmp_path / "services.log"
    with log.open("w") as target:
        assert demo._launch([sys.executable, "-c", script], 3.0, target) is None
    assert "stopping everything" in log.read_text()  # the launcher was asked to stop its services


def test_more_than_five_runs_ask_the_report_for_one_row_per_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    commands: list[list[str]] = []

    class Completed:
        returncode, stdout = 0, TABLE

    monkeypatch.setattr(demo.subprocess, "run", lambda command, **_: commands.append(command) or Completed())
    settings = demo.DemoSettings(scenarios=("a",), report_dir=tmp_path, seeds=(1,), port=None,
                                 pacing="lockstep", launcher_timeout_s=10)
    for count in (demo.RUNS_TABLE_AFTER, demo.RUNS_TABLE_AFTER + 1):
        demo.build_reports(settings, [tmp_path / f"r{i}" / "recording.mcap" for i in range(count)])
    assert [c[c.index("--table") + 1] for c in commands] == ["metrics", "runs"]
