"""Issue 19: a look-alike crossing close in front of the following robot, closed loop.

The full process graph on ``lookalike_crossing`` (lockstep, the first 9 s: the crossing is at
about 6.5 s). Judged on what the camera could see (``lab.report.judge``):

* the robot touches nobody (the bumper's ``BaseContact``);
* PL leaves 0 within 0.3 s of sim time of the first track whose box centre lies on her visible
  pixels, and no track on her is learned;
* it drives no further on a track on her than the 0.3 s allow (the command in effect moving).
"""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from lab.report.judge import box_subject
from tests.closed_loop.analysis import judge_run
from tests.closed_loop.graph import running_graph
from tests.closed_loop.timeline import timeline

pytestmark = [pytest.mark.integration, pytest.mark.load_tolerant]
log = logging.getLogger("tests.closed_loop")

PL_LEAVES_0_WITHIN_S = 0.3
SIM_SECONDS = 9.0


def test_a_lookalike_crossing_in_front_is_caught_not_learned_and_not_run_into(
        free_port: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HF_MOTION_SAFETY_ENABLED", "true")   # the obstacle limiter (off by default)
    with running_graph(free_port, tmp_path) as (graph, watch):
        with graph.sim("lookalike_crossing", "--lockstep", "--lockstep-timeout-s", "0.5",
                       "--duration-s", str(SIM_SECONDS)) as sim:
            sim.process.wait(60.0 + 8.0 * SIM_SECONDS)
        streams = watch.snapshot()
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    tracks = [t for _, t in streams.tracks]
    on_her = [t for t in tracks if box_subject(t, truth_at.get(t.stamp_ns)) == "lookalike"]
    verdict = judge_run(streams)
    log.info("lookalike_crossing: %d tracks on her (PL %s), collisions %s, contact %s s, closest %s m, "
             "moving on her %.2f s", len(on_her), [t.pl for t in on_her], verdict.collisions, verdict.contact_s,
             verdict.min_clearance_m, verdict.on_non_target_s)
    assert len(streams.truth) >= SIM_SECONDS * 30 - 2, "the simulator did not run to the end"
    problems = []
    if verdict.collisions != 0 or verdict.contact_s != 0.0:
        problems.append(f"touched something: {verdict.collisions} bumps, {verdict.contact_s} s in contact")
    if not on_her:
        problems.append("the box never moved onto her: this run does not show the crossing")
    else:
        first = on_her[0].stamp_ns
        left = next((t.stamp_ns for t in tracks if t.stamp_ns >= first and t.pl != 0), None)
        if left is None or (left - first) / 1e9 > PL_LEAVES_0_WITHIN_S:
            problems.append(f"PL left 0 {None if left is None else (left - first) / 1e9} s after the box moved "
                            f"onto her (bar {PL_LEAVES_0_WITHIN_S} s)")
        learned = [t.stamp_ns / 1e9 for t in on_her if t.learned]
        if learned:
            problems.append(f"learned {len(learned)} frame(s) of her, at {learned[:5]} s")
    if verdict.on_non_target_s > PL_LEAVES_0_WITHIN_S:
        problems.append(f"drove {verdict.on_non_target_s:.2f} s on her: {verdict.on_non_target_examples}")
    if problems:
        start = (on_her[0].stamp_ns / 1e9 - 1.0) if on_her else 5.0
        pytest.fail("lookalike_crossing:\n- " + "\n- ".join(problems) + "\n" + timeline(streams, start, start + 2.0))
