"""The line-of-sight check of lab/report/sightline.py on scripted ground truth and the hall map."""

from __future__ import annotations

from lab.report.sightline import Scene, in_sight, scene_of, sightline
from shared.schemas import Box, GroundTruth, PersonState, RobotPose

ROBOT = RobotPose(stamp_ns=0, seq=0, x=0.0, y=0.0, yaw=0.0, source="truth")
OPEN = Scene((), ())
WALL = Scene((((-1.0, 1.0), (1.0, 1.0)),), ())


def beside(i: int, man_at: tuple[float, float] | None = None, visible: float = 0.0) -> GroundTruth:
    """She stands 2 m to the robot's left (outside the 58-degree view), optionally a man between."""
    people = [PersonState(person_id="target", x=0.0, y=2.0, yaw=0.0, is_target=True)]
    if man_at is not None:
        people.append(PersonState(person_id="man", x=man_at[0], y=man_at[1], yaw=0.0, is_target=False))
    box = Box(x=300, y=100, w=60, h=200) if visible > 0 else None
    return GroundTruth(stamp_ns=round(i * 1e9 / 30), seq=i, frame_seq=i, target_box=box, visible_fraction=visible,
                       people=tuple(people), robot=ROBOT)


def test_a_wall_or_a_man_between_blocks_the_sight_and_open_floor_does_not() -> None:
    assert in_sight(beside(0), OPEN) is True
    assert in_sight(beside(0), WALL) is False
    assert in_sight(beside(0, man_at=(0.05, 1.0)), OPEN) is False
    assert in_sight(beside(0, man_at=(1.0, 1.0)), OPEN) is True


def test_the_hall_doorway_lintel_does_not_block_but_its_walls_do() -> None:
    hall = scene_of("hall")
    assert not any(abs(a[1] - 4.0) < 1e-9 and 4.3 <= min(a[0], b[0]) < max(a[0], b[0]) <= 5.5
                   for a, b in hall.segments)   # the lintel over the door (x 4.3-5.5) is no segment
    robot = RobotPose(stamp_ns=0, seq=0, x=4.25, y=3.43, yaw=1.41, source="truth")
    behind_wall = PersonState(person_id="target", x=3.4, y=4.45, yaw=0.0, is_target=True)
    in_door = PersonState(person_id="target", x=4.9, y=4.6, yaw=0.0, is_target=True)
    for person, expected in ((behind_wall, False), (in_door, True)):
        g = GroundTruth(stamp_ns=0, seq=0, frame_seq=0, target_box=None, visible_fraction=0.0,
                        people=(person,), robot=robot)
        assert in_sight(g, hall) is expected


def test_the_longest_spell_counts_only_outside_frames_in_sight() -> None:
    frames = [beside(i, visible=1.0) for i in range(10)] + [beside(i) for i in range(10, 40)] + \
             [beside(i, man_at=(0.05, 1.0)) for i in range(40, 70)] + [beside(i, visible=1.0) for i in range(70, 80)]
    s = sightline([(g.stamp_ns / 1e9, g) for g in frames], OPEN)
    assert abs(s.longest_out_s - 2.0) < 0.05 and abs(s.outside_fov_s - 2.0) < 0.05
    assert abs(s.outside_in_sight_s - 1.0) < 0.05
