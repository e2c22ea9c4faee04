"""The judge's visible-pixel, collision and sim-time measures on scripted streams (no processes)."""

from __future__ import annotations

import math

import numpy as np

from lab.report.judge import box_subject, commands_in_effect, judge
from services.sim.simulation import visible_ids
from shared.schemas import (
    BaseContact,
    Box,
    GroundTruth,
    PersonState,
    RobotPose,
    TargetTrack,
    VelocityCommand,
    VisibleIds,
)

DT = 1.0 / 30.0
ROBOT = RobotPose(stamp_ns=0, seq=0, x=0.0, y=0.0, yaw=0.0, source="truth")
W, H = 640, 480


def id_map(columns: dict[int, tuple[int, int]]) -> VisibleIds:
    """Person k visible over the image columns ``columns[k]`` (their whole height)."""
    ids = np.full((H, W), -1, np.int16)
    for k, (u0, u1) in columns.items():
        ids[:, u0:u1] = k
    return visible_ids(ids, 4)


def truth(i: int, ids: VisibleIds, lookalike_x: float = 1.0, visible: float = 1.0,
          target_x: float = 2.5) -> GroundTruth:
    people = (PersonState(person_id="target", x=target_x, y=0.0, yaw=math.pi, is_target=True),
              PersonState(person_id="lookalike", x=lookalike_x, y=0.0, yaw=math.pi / 2, is_target=False))
    return GroundTruth(stamp_ns=round(i * DT * 1e9), seq=i, frame_seq=i,
                       target_box=Box(x=280, y=100, w=80, h=300) if visible > 0 else None,
                       visible_fraction=visible, people=people, robot=ROBOT, visible_ids=ids)


def track(i: int, centre_u: float, depth: float) -> TargetTrack:
    box = Box(x=centre_u - 30, y=150, w=60, h=120)
    return TargetTrack(stamp_ns=round(i * DT * 1e9), seq=i, frame_seq=i, track_id=0, box=box, center=box.center,
                       depth_m=depth, psr=20.0, psr_aver=20.0, pl=0, learned=True, latency_ms=10.0)


def command(i: int, linear: float, reason: str = "following") -> VelocityCommand:
    return VelocityCommand(stamp_ns=round(i * DT * 1e9), seq=i, linear=linear, angular=0.0, reason=reason)


def test_the_id_map_samples_the_renderers_person_ids() -> None:
    ids = id_map({0: (300, 340), 1: (100, 120)})
    assert (ids.columns, ids.rows) == (160, 120)
    assert ids.person_at(320, 200) == 0 and ids.person_at(110, 10) == 1
    assert ids.person_at(500, 200) is None and ids.person_at(-5, 200) is None and ids.person_at(320, 480) is None


def test_a_box_on_a_bystander_in_front_of_her_is_on_him_not_on_her() -> None:
    """The old rule used her projected outline, which covers the man crossing in front of her."""
    ids = id_map({0: (260, 290), 1: (290, 380)})   # he hides the middle of her body
    g = truth(0, ids)
    assert box_subject(track(0, 320, depth=0.85), g) == "lookalike"      # centre on him, his depth
    assert box_subject(track(0, 275, depth=2.35), g) == "target"         # centre on her visible strip
    assert box_subject(track(0, 500, depth=3.0), g) == "background"


def test_depth_decides_when_the_centre_falls_on_him_but_the_box_measures_her() -> None:
    ids = id_map({0: (200, 440), 1: (300, 340)})   # a thin arm of his in front of her torso
    g = truth(0, ids)
    assert box_subject(track(0, 320, depth=2.35), g) == "target"
    assert box_subject(track(0, 320, depth=0.9), g) == "lookalike"


def test_a_truth_without_ids_leaves_the_decision_to_the_caller() -> None:
    g = truth(0, id_map({0: (0, 10)})).model_copy(update={"visible_ids": None})
    assert box_subject(track(0, 320, depth=2.0), g) is None


def test_time_on_a_bystander_is_sim_time_under_the_command_in_effect() -> None:
    """10 frames with the box on him and the robot driving = 0.33 s, whatever the wall clock did."""
    on_him, on_her = id_map({1: (280, 360)}), id_map({0: (280, 360)})
    truths, tracks, commands = [], [], []
    for i in range(30):
        wall = 3.0 * i * DT  # a slow machine: three times slower than sim time
        truths.append((wall, truth(i, on_him if 10 <= i < 20 else on_her)))
        tracks.append((wall + 0.01, track(i, 320, depth=0.85 if 10 <= i < 20 else 2.35)))
        commands.append((wall + 0.02, command(i, 0.5)))
    verdict = judge(truths, tracks, commands)
    assert math.isclose(verdict.on_non_target_s, 10 * DT, rel_tol=1e-6)
    assert verdict.on_non_target_examples and "lookalike" in verdict.on_non_target_examples[0]
    stopped = [(w, c.model_copy(update={"linear": 0.0, "reason": "stopped-lost"})) for w, c in commands]
    assert judge(truths, tracks, stopped).on_non_target_s == 0.0


def test_braking_on_him_is_stopping_but_a_moving_command_on_a_pl_0_track_on_him_counts() -> None:
    """Motion's brake ramp after PL left 0 (stop reason, speed falling) is the robot stopping; a stop
    reason whose speed grows, or a following command, on a box on him is following him."""
    on_him, on_her = id_map({1: (280, 360)}), id_map({0: (280, 360)})
    truths, tracks = [], []
    for i in range(20):
        truths.append((i * DT, truth(i, on_him if 10 <= i < 15 else on_her)))
        tracks.append((i * DT + 0.01, track(i, 320, depth=0.85 if 10 <= i < 15 else 2.35)))

    def run(plan: dict[int, tuple[float, str]]) -> tuple[float, float]:
        default = {True: (0.7, "following"), False: (0.0, "stopped-lost")}
        commands = [(i * DT + 0.02, command(i, *plan.get(i, default[i < 10]))) for i in range(20)]
        verdict = judge(truths, tracks, commands)
        return verdict.on_non_target_s, verdict.braking_on_non_target_s

    ramp = {10: (0.37, "stopped-lost"), 11: (0.04, "stopped-lost")}
    moving_s, braking_s = run(ramp)
    assert moving_s == 0.0 and math.isclose(braking_s, 2 * DT, rel_tol=1e-6)
    late = {10: (0.7, "limit"), 11: (0.37, "stopped-lost"), 12: (0.04, "stopped-lost")}   # one PL 0 frame on him
    moving_s, braking_s = run(late)
    assert math.isclose(moving_s, DT, rel_tol=1e-6) and math.isclose(braking_s, 2 * DT, rel_tol=1e-6)
    speeding_up = {10: (0.37, "stopped-lost"), 11: (0.5, "stopped-lost")}                # not braking
    assert math.isclose(run(speeding_up)[0], DT, rel_tol=1e-6)
    reversing = {10: (0.37, "stopped-lost"), 11: (-0.1, "stopped-lost")}
    assert math.isclose(run(reversing)[0], DT, rel_tol=1e-6)


def test_standing_while_in_view_out_of_view_and_the_personal_zone() -> None:
    ids = id_map({0: (280, 360)})
    truths, commands = [], []
    for i in range(300):   # 10 s: stands 2-7.5 s while in view; out of view 8-9.5 s
        out = 240 <= i < 285
        truths.append((i * DT, truth(i, ids, visible=0.0 if out else 1.0, target_x=1.0 if i < 30 else 2.5)))
        commands.append((i * DT + 0.01, command(i, 0.0, "stopped-lost") if 60 <= i < 225 else command(i, 0.4)))
    verdict = judge(truths, [], commands)
    assert math.isclose(verdict.longest_standing_in_view_s, 165 * DT, rel_tol=1e-6)
    assert math.isclose(verdict.longest_out_of_view_s, 45 * DT, rel_tol=1e-6)
    assert math.isclose(verdict.personal_zone_s, 30 * DT, rel_tol=1e-6)
    assert verdict.collisions is None and verdict.followbench_success is None   # no bumper stream


def test_a_collision_or_a_long_loss_fails_followbench() -> None:
    ids = id_map({0: (280, 360)})
    truths = [(i * DT, truth(i, ids)) for i in range(60)]
    clean = [(i * DT, BaseContact(stamp_ns=i, seq=i, bumps=0, contact_s=0.0, clearance_m=0.8 - i / 100))
             for i in range(60)]
    verdict = judge(truths, [], [], clean)
    assert verdict.followbench_success is True and verdict.collisions == 0
    assert math.isclose(verdict.min_clearance_m or 0.0, 0.21)
    bumped = clean + [(2.0, BaseContact(stamp_ns=61, seq=61, bumps=1, contact_s=0.1, touching=("pillar",),
                                        clearance_m=0.0))]
    verdict = judge(truths, [], [], bumped)
    assert verdict.followbench_success is False and verdict.collisions == 1 and verdict.contact_s == 0.1
    lost = [(i * DT, truth(i, ids, visible=0.0 if i > 20 else 1.0)) for i in range(200)]
    assert judge(lost, [], [], clean).followbench_success is False          # out of view 6 s


def test_the_longest_loss_is_split_into_outside_the_field_of_view_and_hidden_inside_it() -> None:
    """She is hidden straight ahead for 1 s (a pillar), then out of view 2 s while 90 degrees to the
    left of the robot (which had not turned): 2 s of that 3 s spell count as outside the view."""
    ids = id_map({0: (280, 360)})
    truths = []
    for i in range(150):
        g = truth(i, ids, visible=1.0 if i < 30 or i >= 120 else 0.0)
        if 60 <= i < 120:     # beside the robot, out of its 58 degree view
            g = g.model_copy(update={"people": (g.people[0].model_copy(update={"x": 0.1, "y": 2.0}), g.people[1])})
        truths.append((i * DT, g))
    verdict = judge(truths, [], [])
    assert math.isclose(verdict.longest_out_of_view_s, 90 * DT, rel_tol=1e-6)
    assert math.isclose(verdict.longest_out_outside_fov_s, 60 * DT, rel_tol=1e-6)


def test_a_command_counts_from_its_arrival_to_the_next_frame() -> None:
    ids = id_map({0: (280, 360)})
    truths = [(float(i), truth(i, ids)) for i in range(3)]
    commands = [(0.5, command(0, 0.3)), (0.9, command(0, 0.4)), (2.5, command(2, 0.0, "stopped-lost"))]
    frames = commands_in_effect(truths, commands)
    assert [None if f.command is None else f.command.linear for f in frames] == [0.4, 0.4, 0.0]


def test_her_true_speed_decides_where_the_distance_goal_applies() -> None:
    from lab.report.metrics import Received, compute_metrics, target_speeds

    ids = id_map({0: (280, 360)})
    truths, tracks = [], []
    for i in range(90):   # 1.0 m/s for 1 s, then 1.5 m/s (faster than the base) for 2 s
        x = 2.5 + (i / 30 if i < 30 else 1.0 + 1.5 * (i - 30) / 30)
        g = truth(i, ids, target_x=x)
        truths.append(Received(round(i * DT * 1e9), g))
        tracks.append(Received(round(i * DT * 1e9) + 1, track(i, 320, depth=x - 0.2)))
    speeds = target_speeds(truths)
    assert math.isclose(speeds[truths[20].msg.stamp_ns], 1.0, rel_tol=1e-6)
    assert math.isclose(speeds[truths[80].msg.stamp_ns], 1.5, rel_tol=1e-6)
    metrics = compute_metrics(truths, tracks, [], [])
    assert metrics.distance_error_reachable_median_m is not None
    assert metrics.distance_error_reachable_median_m < metrics.distance_error_median_m


def test_the_last_frame_is_judged_by_its_answer_not_by_the_stop_at_shutdown() -> None:
    ids = id_map({0: (280, 360)})
    truths = [(float(i), truth(i, ids)) for i in range(3)]
    answered = [(0.5, command(0, 0.3)), (1.5, command(1, 0.3)), (2.4, command(2, 0.3))]
    shutdown = answered + [(2.6, command(2, 0.0, "stopped-stale"))]   # the services stopping after the run
    for commands in (answered, shutdown):
        assert [f.command.linear for f in commands_in_effect(truths, commands) if f.command] == [0.3, 0.3, 0.3]
    unanswered = answered[:2] + [(2.6, command(1, 0.0, "stopped-stale"))]   # nothing on the last track
    assert commands_in_effect(truths, unanswered)[-1].command == answered[1][1]
