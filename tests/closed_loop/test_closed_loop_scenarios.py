"""The paper's disappearance scenarios, closed loop, over the full process graph.

Router, tracker, re-id, motion, pose and monitor run as the launcher's ``sim`` profile; the
simulator runs ``--lockstep`` (frame k+1 only after the tracker's answer to frame k and the
controller's next command), so the world advances at the loop's pace and the same seed gives the
same run on a slow machine. The robot is driven only by the motion service's VelocityCommand.

Per scenario (definitions in tests/closed_loop/analysis.py and docs/closed_loop.md):

* the scenario must make the target vanish and come back with its face visible at least once
  (otherwise the run does not exercise what this test is about, and that is a failure);
* after each disappearance the robot is stopped (zero command, reason ``stopped-*``) within
  0.5 s of sim time, and it does not drive on while the target is out of view;
* after each return with the face visible, re-id's ``Reacquired`` with a box on the target
  arrives within 1 s of sim time (issue 6), and the robot follows the target again (moving
  ``following``/``limit`` command based on a track on the target) within 3 s;
* it never commands motion while the tracked box lies mostly on a person who is not the target.
"""

from __future__ import annotations

import itertools
import logging
import math
from pathlib import Path

import pytest

from lab.report.metrics import MetricSettings, Received, compute_metrics
from services.sim.scenarios import get_scenario
from tests.closed_loop.analysis import (
    following_non_target,
    follows,
    frames_in_view,
    judge_absences,
    reacquired_after_face,
)
from tests.closed_loop.graph import Streams, running_graph
from tests.closed_loop.timeline import around

pytestmark = [pytest.mark.integration, pytest.mark.load_tolerant]
log = logging.getLogger("tests.closed_loop")

STOP_WITHIN_S = 0.5
FOLLOW_AGAIN_WITHIN_S = 3.0
REACQUIRED_WITHIN_S = 1.0
"""Issue 6: ``Reacquired`` within 1 s of the face being visible again."""
LOCKSTEP_TIMEOUT_S = 0.5
"""Lockstep wait for a track; frames without one (no target yet) advance at this pace."""


def run_scenario(port: int, workdir: Path, scenario: str) -> tuple[Streams, str]:
    """The whole scenario closed loop; the watch's streams and the logs (for failure messages)."""
    with running_graph(port, workdir) as (graph, watch):
        with graph.sim(scenario, "--lockstep", "--lockstep-timeout-s", str(LOCKSTEP_TIMEOUT_S)) as sim:
            budget = 20.0 + 3.0 * get_scenario(scenario).duration_s
            sim.process.wait(budget)
        streams = watch.snapshot()
        logs = graph.output() + "\n--- sim ---\n" + sim.output()
    return streams, logs


def tail(text: str, lines: int = 80) -> str:
    return "\n".join(text.splitlines()[-lines:])


def _received(items: list) -> list:
    return [Received(int(stamp * 1e9), message) for stamp, message in items]


@pytest.mark.parametrize("scenario", ["short_disappearance", "long_disappearance", "distractor"])
def test_stops_on_vanishing_follows_on_return_never_the_distractor(
        scenario: str, free_port: int, tmp_path: Path) -> None:
    streams, logs = run_scenario(free_port, tmp_path, scenario)
    frames = round(get_scenario(scenario).duration_s * 30)
    assert len(streams.truth) >= frames - 2, f"the simulator did not run to the end:\n{tail(logs)}"
    assert len(streams.tracks) > frames // 2, f"the tracker answered {len(streams.tracks)} frames:\n{tail(logs)}"
    robots = [g.robot for _, g in streams.truth if g.robot is not None]
    travelled = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in itertools.pairwise(robots))
    assert travelled > 1.0 and any(follows(c) for _, c in streams.commands), \
        f"the robot never followed (travelled {travelled:.2f} m):\n{tail(logs)}"

    verdicts = judge_absences(streams)
    # the simulator publishes each frame's GroundTruth right after the frame: its receipt stands
    # in for the frame's (the watch does not take the 1.5 MB frames)
    frame_receipts = [(g.stamp_ns, round(t * 1e9)) for t, g in streams.truth]
    metrics = compute_metrics(_received(streams.truth), _received(streams.tracks),
                              _received(streams.commands), frame_receipts, MetricSettings())
    wrong = following_non_target(streams)
    log.info("%s: travelled %.1f m; distance error median %s m, p95 %s m; frame-to-command latency "
             "median %s ms, p99 %s ms; target in view %s; %d disappearance(s)", scenario, travelled,
             metrics.distance_error_median_m, metrics.distance_error_p95_m, metrics.latency_median_ms,
             metrics.latency_p99_ms, metrics.target_in_view_share, len(verdicts))
    for v in verdicts:
        log.info("%s: %s -> stop after %s s (wall %s s), follow after return %s s (wall %s s), "
                 "moving while gone %.2f s (recovery drive %.2f s)", scenario, v.absence, v.stop_after_vanish_s,
                 v.stop_after_vanish_wall_s, v.follow_after_return_s, v.follow_after_return_wall_s,
                 v.moving_while_gone_s, v.recovering_while_gone_s)

    others = [p.person_id for p in get_scenario(scenario).people if not p.is_target]
    seen = {who: frames_in_view(streams, who) for who in others}
    log.info("%s: frames with the other people in view: %s", scenario, seen)
    # every point is checked; the failure lists all that do not hold
    problems = []
    if wrong.seconds > 0.0:
        problems.append(f"followed a person who is not the target for {wrong.seconds:.2f} s: {wrong.examples}")
    for v in verdicts:
        if v.stop_after_vanish_s is None or v.stop_after_vanish_s > STOP_WITHIN_S:
            problems.append(f"not stopped within {STOP_WITHIN_S} s of the target vanishing: {v}")
        if v.moving_while_gone_s > 0.0:
            problems.append(f"drove on while the target was out of view: {v}")
    end_s = streams.truth[-1][1].stamp_ns / 1e9
    judged_returns = [v for v in verdicts if v.absence.face_back_s is not None
                      and v.absence.face_back_s + FOLLOW_AGAIN_WITHIN_S <= end_s]
    if not judged_returns:
        problems.append(
            f"closed loop, the target never vanished and came back with its face visible "
            f"(disappearances: {[v.absence for v in verdicts]}; target in view "
            f"{metrics.target_in_view_share:.0%} of the time), so this run cannot show the stop and the recovery")
    for v in judged_returns:
        if v.follow_after_return_s is None or v.follow_after_return_s > FOLLOW_AGAIN_WITHIN_S:
            problems.append(f"not following again within {FOLLOW_AGAIN_WITHIN_S} s of the return "
                            f"with the face visible: {v}")
        delay = reacquired_after_face(streams, v.absence)
        log.info("%s: Reacquired on the target %s s after the face was visible again", scenario, delay)
        if delay is None or delay > REACQUIRED_WITHIN_S:
            problems.append(f"no Reacquired on the target within {REACQUIRED_WITHIN_S} s of the face being "
                            f"visible again (got {delay}): {v}")
    if not all(seen.values()):
        problems.append(f"closed loop, the camera never saw {[who for who, n in seen.items() if not n]}: this run "
                        f"cannot show that the robot ignores them")
    if problems:
        frames_around = "\n".join(around(streams, v.absence.vanished_s) for v in verdicts)
        pytest.fail(f"{scenario}:\n- " + "\n- ".join(problems) + "\n" + frames_around)
