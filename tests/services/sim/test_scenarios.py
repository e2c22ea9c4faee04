"""Every scenario renders deterministically from its seed and tells the story it is named for."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from services.sim.render_file import render_messages, render_to_mcap
from services.sim.scenarios import SCENARIOS, get_scenario
from services.sim.simulation import SimSettings, Simulation
from services.sim.walking import Timeline, Walk
from shared.codec import decode, encode
from shared.keys import Keys
from shared.schemas import GroundTruth, RGBDFrame
from tests.services.sim.sim_studio import LOW_RES, mask_box

SETTINGS = SimSettings()
KEYS = Keys("robot1")
FRAMES = 4


def _digest(scenario: str, seed: int) -> str:
    digest = hashlib.sha256()
    for topic, message in render_messages(scenario, seed, SETTINGS, KEYS, duration_s=FRAMES / SETTINGS.fps):
        digest.update(topic.key.encode())
        digest.update(encode(message))
    return digest.hexdigest()


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_same_seed_same_bytes_other_seed_other_bytes(scenario: str) -> None:
    first = _digest(scenario, 3)
    assert _digest(scenario, 3) == first
    assert _digest(scenario, 4) != first


def test_mcap_render_is_byte_identical(tmp_path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    count = render_to_mcap("turn_and_fast", 5, a, SETTINGS, KEYS, duration_s=3 / SETTINGS.fps)
    render_to_mcap("turn_and_fast", 5, b, SETTINGS, KEYS, duration_s=3 / SETTINGS.fps)
    assert count == 12
    assert a.read_bytes() == b.read_bytes()
    from shared.recording.mcapfile import RecordingReader

    reader = RecordingReader(a)
    messages = list(reader)
    assert reader.complete and not reader.damage
    assert [m.schema_name for m in messages[:4]] == ["rgbd_frame", "ground_truth", "robot_pose", "robot_pose"]
    frame = decode(messages[0].payload, RGBDFrame)
    assert frame.rgb.shape == (480, 640, 3) and frame.depth.dtype == np.uint16
    assert messages[0].key == KEYS.frames.key and messages[1].key == KEYS.ground_truth.key


def test_messages_are_valid_and_consistent() -> None:
    sim = Simulation(get_scenario("turn_and_fast"), 1, SETTINGS)
    for step in sim.run(3):
        assert isinstance(step.frame, RGBDFrame) and isinstance(step.truth, GroundTruth)
        assert step.frame.seq == step.truth.frame_seq == step.index
        assert step.frame.stamp_ns == step.truth.stamp_ns == round(step.index * 1e9 / 30)
        assert step.frame.intrinsics.fx == 575.0 and step.frame.intrinsics.cx == 319.5
        assert step.odometry.source == "odometry" and step.odometry.frame_id == "odom"
        assert step.slam.source == "slam" and step.slam.frame_id == "map"
        assert step.truth.robot.source == "truth"
        assert [p.is_target for p in step.truth.people] == [True]
        assert step.truth.target_box is not None and step.truth.visible_fraction > 0.99
        box = mask_box(step.buffers.ids == 0)
        assert step.truth.target_box.iou(box) >= 0.9


def _absences(visible: list[float], fps: float) -> list[tuple[float, float | None]]:
    """(vanished, returned) times: gone below 0.1 visible, back at 0.5 (the closed-loop judge's
    hysteresis, tests/closed_loop/analysis.py)."""
    spells, gone_since = [], None
    for i, v in enumerate(visible):
        if gone_since is None and v < 0.1:
            gone_since = i / fps
        elif gone_since is not None and v >= 0.5:
            spells.append((gone_since, i / fps))
            gone_since = None
    return spells + ([] if gone_since is None else [(gone_since, None)])


def _run_open_loop(name: str) -> tuple[Simulation, list[GroundTruth], list[tuple[float, float | None]]]:
    """The scenario open loop at low resolution: the simulation, its ground truth, the absences."""
    sim = Simulation(get_scenario(name), 1, LOW_RES)
    truths = [step.truth for step in sim.run()]
    visible = [t.visible_fraction if t.target_box is not None else 0.0 for t in truths]
    return sim, truths, _absences(visible, SETTINGS.fps)


def test_short_disappearance_hides_target_about_a_second() -> None:
    sim, truths, spells = _run_open_loop("short_disappearance")
    assert len(spells) == 1 and spells[0][1] is not None, spells     # one disappearance, and back
    assert 0.5 <= spells[0][1] - spells[0][0] <= 2.0, spells         # ... of about a second
    returned = spells[0][1]
    facing = [t for t in truths if t.stamp_ns / 1e9 >= returned and _faces_robot(t)]
    assert facing, "the target never faces the robot after its return"
    assert sim.bumps == 0                                             # the follower never hit the pillar


def _faces_robot(truth) -> bool:
    """Target within 45 deg of facing the robot and no farther than 3.5 m (face detectable)."""
    target = next(p for p in truth.people if p.is_target)
    to_robot = math.atan2(truth.robot.y - target.y, truth.robot.x - target.x)
    off = abs((to_robot - target.yaw + math.pi) % (2 * math.pi) - math.pi)
    return math.degrees(off) <= 45.0 and math.hypot(truth.robot.x - target.x, truth.robot.y - target.y) <= 3.5


def test_distractor_lookalike_shows_while_target_is_away() -> None:
    sim = Simulation(get_scenario("distractor"), 1, LOW_RES)
    away, lookalike_while_away, back = 0, 0, False
    for step in sim.run():
        hidden = step.truth.visible_fraction < 0.2
        away += hidden
        if hidden and np.count_nonzero(step.buffers.ids == 1) > 50:
            lookalike_while_away += 1
        back = step.truth.visible_fraction > 0.95
    assert away / SETTINGS.fps > 5.0                   # a long disappearance ...
    assert lookalike_while_away / SETTINGS.fps > 2.0   # ... during which the look-alike is in view
    assert back                                        # and the target is back at the end


def test_long_disappearance_away_several_seconds_returns_facing_the_robot() -> None:
    sim, truths, spells = _run_open_loop("long_disappearance")
    assert len(spells) == 1 and spells[0][1] is not None, spells     # one disappearance, and back
    assert spells[0][1] - spells[0][0] >= 5.0, spells                 # out of view for several seconds
    assert any(t.stamp_ns / 1e9 >= spells[0][1] and _faces_robot(t) for t in truths)
    assert sim.bumps == 0


@pytest.mark.parametrize("scenario", ["long_disappearance", "distractor"])
def test_door_scenarios_lose_the_robot_at_a_walking_pace(scenario: str) -> None:
    """The target never outruns the robot: she walks (<= 1.3 m/s, the base's cap) and the door
    frame hides her; before that the robot follows her steadily for several seconds."""
    target = next(p for p in get_scenario(scenario).people if p.is_target)
    walks = [a for a in target.script.actions if isinstance(a, Walk)]
    assert max(w.speed for w in walks) <= 1.3
    sim = Simulation(get_scenario(scenario), 1, LOW_RES)
    vanished = next((step.time_s for step in sim.run() if step.truth.visible_fraction < 0.1), None)
    assert vanished is not None, "the target never vanished"
    timeline = Timeline(target.script)
    walking = sum(min(s.t1, vanished) - s.t0 for s in timeline.segments if s.walking and s.t0 < vanished)
    assert walking >= 8.0, walking
