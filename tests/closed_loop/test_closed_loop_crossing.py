"""Issue 19: a look-alike crossing close in front of the following robot, closed loop.

The full process graph on ``lookalike_crossing``, seed 3, under the whole lockstep contract (as
``./run demo`` runs it: tracker, re-id and motion answer every frame on its own clock, so a run
does not depend on the machine's speed); the first ``SIM_SECONDS`` s, the crossing is at about
6.5 s. Judged on what the camera could see (``lab.report.judge``):

* the robot touches nobody (the bumper's ``BaseContact``);
* no track whose box centre lies on her visible pixels has PL 0 (PL leaves 0 on or before the
  first frame of the box on her), and none is learned;
* no command moves the robot on a track on her, braking aside (``lab.report.judge.braking``).

Seed 3 is the seed whose box reached her before its depth did: before the central-occlusion
rule (``services.tracker.credibility_motion``, ``centre_share``) one PL 0 frame of her and a
+0.71 m/s command on it, which this test fails on. Re-id's identity check is off here: it is the
second line, and where it catches her it hides a tracker that does not (with the tracker's rule
removed it caught her in some runs, and this test passed); it has its own tests.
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

SEED = 3
SIM_SECONDS = 7.5
LOCKSTEP_EXTRAS = ("tracker=--lockstep", "reid=--lockstep", "motion=--lockstep")


def test_a_lookalike_crossing_in_front_is_caught_not_learned_and_not_run_into(
        free_port: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HF_MOTION_SAFETY_ENABLED", "true")    # the obstacle limiter (the default; kept explicit)
    monkeypatch.setenv("HF_REID_IDENTITY_ENABLED", "false")   # the tracker's own catch (module docstring)
    with running_graph(free_port, tmp_path, extras=LOCKSTEP_EXTRAS) as (graph, watch):
        with graph.sim("lookalike_crossing", "--lockstep", "--lockstep-reid", "--seed", str(SEED),
                       "--lockstep-timeout-s", "0.5", "--duration-s", str(SIM_SECONDS)) as sim:
            sim.process.wait(60.0 + 8.0 * SIM_SECONDS)
        streams = watch.snapshot()
    truth_at = {g.stamp_ns: g for _, g in streams.truth}
    tracks = [t for _, t in streams.tracks]
    on_her = [t for t in tracks if box_subject(t, truth_at.get(t.stamp_ns)) == "lookalike"]
    verdict = judge_run(streams)
    log.info("lookalike_crossing seed %d: %d tracks on her (PL %s), collisions %s, contact %s s, closest %s m, "
             "moving on her %.2f s, braking on her %.2f s", SEED, len(on_her), [t.pl for t in on_her],
             verdict.collisions, verdict.contact_s, verdict.min_clearance_m, verdict.on_non_target_s,
             verdict.braking_on_non_target_s)
    assert len(streams.truth) >= SIM_SECONDS * 30 - 2, "the simulator did not run to the end"
    problems = []
    if verdict.collisions != 0 or verdict.contact_s != 0.0:
        problems.append(f"touched something: {verdict.collisions} bumps, {verdict.contact_s} s in contact")
    if not on_her:
        problems.append("the box never moved onto her: this run does not show the crossing")
    credible = [t.stamp_ns / 1e9 for t in on_her if t.pl == 0]
    if credible:
        problems.append(f"{len(credible)} track(s) on her at PL 0, at {credible[:5]} s")
    learned = [t.stamp_ns / 1e9 for t in on_her if t.learned]
    if learned:
        problems.append(f"learned {len(learned)} frame(s) of her, at {learned[:5]} s")
    if verdict.on_non_target_s > 0.0:
        problems.append(f"drove {verdict.on_non_target_s:.2f} s on her: {verdict.on_non_target_examples}")
    if problems:
        start = (on_her[0].stamp_ns / 1e9 - 1.0) if on_her else 5.0
        pytest.fail("lookalike_crossing:\n- " + "\n- ".join(problems) + "\n" + timeline(streams, start, start + 2.0))
