"""The named scenarios, after the experiments of Han & Peng (Figs. 8-13).

Every scenario starts with the target standing about 2 m in front of the robot, facing it, for
two seconds (face enrolment and tracker initialisation), then plays its script. The seed varies
the walking pace (+-5 %), textures and sensor noise, never the plot.

The scripts are written for a robot that follows (the motion service's defaults: 1.2 m behind,
at most ~1.2 m/s, no obstacle avoidance). ``turn_and_fast``, ``short_disappearance`` and
``indoor_route`` get away with an escape leg faster than the base (2.2 m/s). In
``long_disappearance`` and ``distractor`` the target loses the robot the way a walking person
does: after ~10 s of steady following at 0.85 m/s (a pace at which the motion service's
stopping-distance cap still lets the robot hold 1.2 m) she walks along the hall's north wall, turns
through the doorway and back west behind the wall; the trailing robot, cutting the corner after
her, ends up ~0.5 m short of the door and the west door frame hides her. She returns into the
doorway ~1.3 m from where that robot stops (lockstep, seed 1: at x 4.3-4.45, y 3.45-3.6, facing
75-95 degrees), in its view and facing it, and walks on round it on an arc before leaving
through the corridor, so the robot turns first and then drives through the middle of the doorway,
clear of its frame. Their open-loop follower (``follow_pursuit``) drives like the motion service,
so recordings show the same story; the others keep the trail follower.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from services.sim.body import Appearance
from services.sim.textures import TextureSpec
from services.sim.walking import Pause, Script, Squat, Turn, WaitUntil, Walk


class PersonSpec(BaseModel):
    """One person of a scenario."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    person_id: str = Field(description="name used in ground truth")
    looks: Appearance = Field(description="clothes, face, hair")
    script: Script = Field(description="what the person does")
    is_target: bool = Field(default=False, description="the person the robot must follow")


class Scenario(BaseModel):
    """A world, its people and how the robot behaves when driven open-loop."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    description: str
    map_name: str = Field(description="map in services/sim/maps/")
    duration_s: float = Field(gt=0, description="length of the scenario, sim seconds")
    robot_start: tuple[float, float, float] = Field(description="x, y (m), yaw (deg) in the map")
    people: tuple[PersonSpec, ...]
    follow_distance_m: float = Field(default=1.6, gt=0, description="open-loop follower keeps this gap")
    follow_max_speed: float = Field(default=0.8, gt=0, description="open-loop follower speed cap, m/s")
    leash_m: float = Field(default=100.0, gt=0, description="open-loop follower stays this close to its start")
    follow_pursuit: bool = Field(default=False, description="open-loop follower drives straight at the target with "
                                                            "the motion service's law instead of along its trail")


TARGET_LOOKS = Appearance(face="astronaut", hair=(122, 92, 58),
                          shirt=TextureSpec(pattern="stripes", colour=(196, 38, 44), colour2=(236, 232, 222),
                                            period_m=0.09),
                          trousers=TextureSpec(pattern="denim", colour=(44, 58, 104)))
LOOKALIKE = Appearance(face="pexels_langer", hair=(150, 112, 74), height_scale=0.98,
                       shirt=TARGET_LOOKS.shirt, trousers=TARGET_LOOKS.trousers)
"""Dressed like the target, but another face."""
PASSER_BY = Appearance(face="pexels_langer", hair=(150, 112, 74), height_scale=1.02,
                       shirt=TextureSpec(pattern="checks", colour=(40, 92, 160), colour2=(226, 220, 200),
                                         period_m=0.12),
                       trousers=TextureSpec(pattern="solid", colour=(52, 50, 48)))


def _target(start: tuple[float, float], robot: tuple[float, float, float], actions: list) -> PersonSpec:
    """The target, starting face to face with the robot (enrolment), then acting."""
    facing = math.degrees(math.atan2(robot[1] - start[1], robot[0] - start[0]))
    return PersonSpec(person_id="target", looks=TARGET_LOOKS, is_target=True,
                      script=Script(start=start, start_yaw_deg=facing,
                                    actions=tuple([Pause(seconds=2.0)] + actions)))


def _turn_and_fast() -> Scenario:
    robot = (0.0, -1.0, 0.0)
    return Scenario(
        name="turn_and_fast", map_name="hall", duration_s=16.0, robot_start=robot,
        description="Fig. 8: the target walks off, moves quickly sideways and turns around twice.",
        people=(_target((2.0, -1.0), robot, [
            Walk(to=(3.6, -1.2), speed=1.2), Walk(to=(4.8, -0.4), speed=1.8), Turn(yaw_deg=180),
            Pause(seconds=1.2), Walk(to=(5.0, -1.7), speed=1.6), Turn(yaw_deg=0),
            Walk(to=(6.0, -0.9), speed=1.6), Turn(yaw_deg=170), Pause(seconds=1.0),
            Walk(to=(5.4, 0.3), speed=1.7), Turn(yaw_deg=180), Pause(seconds=2.0)]),),
        follow_max_speed=1.0)


def _short_disappearance() -> Scenario:
    robot = (1.0, -2.8, 0.0)
    return Scenario(
        name="short_disappearance", map_name="hall", duration_s=16.0, robot_start=robot,
        description="Fig. 9: the target hurries off (faster than the base), steps behind a pillar (hidden "
                    "about a second), comes back out towards the robot and faces it.",
        people=(_target((3.0, -2.8), robot, [
            Walk(to=(7.6, -2.8), speed=2.2), Walk(to=(7.6, -1.5), speed=1.2), Pause(seconds=0.2),
            Walk(to=(7.45, -2.75), speed=1.2), Turn(yaw_deg=175), Pause(seconds=8.0)]),),
        follow_distance_m=1.2, follow_max_speed=1.2)


DOOR_X = 4.9
"""Centre of the hall's doorway (x 4.3-5.5 in its north wall, y = 4); the corridor is behind it."""
WALK = 0.85
"""Steady walking pace, m/s."""
RETURN_SPOT = (4.6, 4.85)
"""Just inside the doorway, ~1.3 m ahead of where the following robot stops. Closed loop it stops
facing 75-100 deg (lockstep runs of distractor and long_disappearance); her head is wholly inside
the image here from those poses, where at x = 4.75 the image border cut it when the robot faced
98-100 deg."""
FACING_ROBOT = -105.0
"""Heading at the return spot that faces the stopped robot."""


def _along_the_wall_and_through_the_door(hide_x: float) -> list:
    """From the enrolment spot 2 m north of the robot: north across the hall, east along its north
    wall to the doorway, through it and back west behind the wall to ``hide_x``. The robot trailing
    ~1.3 m behind along the wall sees her turn into the doorway and the west wall hide her."""
    return [Walk(to=(1.5, 0.0), speed=0.6), Walk(to=(1.5, 3.3), speed=WALK), Walk(to=(DOOR_X, 3.3), speed=WALK),
            Walk(to=(DOOR_X, 4.45), speed=WALK), Walk(to=(hide_x, 4.45), speed=WALK)]


def _back_in_the_doorway_and_on() -> list:
    """Back east behind the wall into the doorway, facing the robot that stopped short of it (face
    re-identification); then round the robot to its right, on an arc at about the follow distance
    (the robot turns rather than drives, so it sets off towards the middle of the doorway, clear of
    its frame), and away through the corridor with the robot following."""
    return [Walk(to=(4.1, 4.7), speed=WALK), Walk(to=RETURN_SPOT, speed=0.6), Turn(yaw_deg=FACING_ROBOT),
            Pause(seconds=2.0), Turn(yaw_deg=-65.0), Pause(seconds=0.4), Walk(to=(5.15, 4.62), speed=0.5),
            Walk(to=(5.45, 4.3), speed=0.5), Walk(to=(6.1, 4.9), speed=WALK), Walk(to=(6.6, 5.3), speed=WALK),
            Walk(to=(8.2, 5.3), speed=WALK), Pause(seconds=1.0)]


def _long_disappearance() -> Scenario:
    robot = (1.5, -2.6, 90.0)
    return Scenario(
        name="long_disappearance", map_name="hall", duration_s=32.0, robot_start=robot,
        description="Fig. 10: the target walks across the hall and along its wall, turns through the door and "
                    "back behind the wall, stays out of view ~6 s, comes back into the doorway facing the robot "
                    "and walks on.",
        people=(_target((1.5, -0.6), robot, _along_the_wall_and_through_the_door(2.9) + [WaitUntil(time_s=19.0)]
                        + _back_in_the_doorway_and_on()),),
        follow_distance_m=1.2, follow_max_speed=1.2, follow_pursuit=True)


def _distractor() -> Scenario:
    robot = (1.5, -2.6, 90.0)
    return Scenario(
        name="distractor", map_name="hall", duration_s=34.0, robot_start=robot,
        description="Figs. 11-12: the target walks across the hall and along its wall, turns through the door and "
                    "back behind the wall; a person dressed like the target comes the same way into the doorway, "
                    "faces the robot, turns away and leaves; later the target comes back into the doorway, faces "
                    "the robot and walks on.",
        people=(
            _target((1.5, -0.6), robot, _along_the_wall_and_through_the_door(2.9) + [WaitUntil(time_s=21.5)]
                    + _back_in_the_doorway_and_on()),
            PersonSpec(person_id="lookalike", looks=LOOKALIKE, script=Script(
                start=(-0.3, 5.4), start_yaw_deg=0.0, actions=(
                    WaitUntil(time_s=12.5), Walk(to=(4.1, 4.8), speed=1.0), Walk(to=RETURN_SPOT, speed=0.6),
                    Turn(yaw_deg=FACING_ROBOT), Pause(seconds=1.5), Turn(yaw_deg=150.0), Pause(seconds=0.5),
                    Walk(to=(3.6, 5.5), speed=1.0), Walk(to=(-0.3, 5.5), speed=1.1)))),
        ),
        follow_distance_m=1.2, follow_max_speed=1.2, follow_pursuit=True)


def _indoor_route() -> Scenario:
    robot = (0.6, 2.6, 0.0)
    return Scenario(
        name="indoor_route", map_name="apartment", duration_s=40.0, robot_start=robot,
        description="Fig. 13: a long route from the living room through a corridor into a bedroom, with "
                    "turns, a squat (a passer-by crosses meanwhile) and a long disappearance (the target "
                    "hurries into the bedroom and round the corner), then it shows itself again.",
        people=(
            _target((2.6, 2.6), robot, [
                Walk(to=(4.6, 3.4), speed=1.0), Walk(to=(6.8, 2.6), speed=1.0), Walk(to=(10.4, 1.8), speed=1.0),
                Turn(yaw_deg=90), Squat(seconds=2.0), Walk(to=(10.7, 4.1), speed=2.2),
                Walk(to=(11.0, 4.7), speed=2.2), Walk(to=(13.5, 4.6), speed=2.2), WaitUntil(time_s=24.0),
                Walk(to=(12.2, 5.5), speed=1.0), Turn(yaw_deg=-128), Pause(seconds=3.0),
                Walk(to=(11.0, 7.8), speed=1.0), Turn(yaw_deg=-90), Pause(seconds=3.0)]),
            PersonSpec(person_id="passer_by", looks=PASSER_BY, script=Script(
                start=(13.5, 1.6), start_yaw_deg=180.0, actions=(
                    WaitUntil(time_s=7.0), Walk(to=(11.0, 1.6), speed=1.1), Walk(to=(11.0, 3.9), speed=1.1),
                    Walk(to=(10.7, 5.0), speed=1.1), Walk(to=(13.3, 9.3), speed=1.1)))),
        ),
        follow_distance_m=1.2, follow_max_speed=1.2)


def _face_to_face() -> Scenario:
    """Not the paper's: for the fault-injection suite (tests/closed_loop/test_faults.py)."""
    robot = (1.0, -2.8, 0.0)
    sway: list = []
    for _ in range(40):
        for y in (-2.45, -3.15):
            sway += [Walk(to=(3.4, y), speed=0.5), Turn(yaw_deg=180.0), Pause(seconds=2.5)]
    return Scenario(
        name="face_to_face", map_name="hall", duration_s=360.0, robot_start=robot,
        description="The target faces the robot ~1.2 m away and steps 0.7 m to one side and back, again and "
                    "again (the robot turns after her): following with her face in view most of the time.",
        people=(_target((3.4, -2.8), robot, sway),),
        follow_distance_m=1.2, follow_max_speed=1.2)


def _stop(at: tuple[float, float], heading_deg: float, speed: float) -> list:
    """Walking people stop within about a step: from ``speed``, the last 0.3 m at falling speed
    (about 2.5 m/s^2 from 1.2 m/s) to a standstill at ``at``, heading ``heading_deg``."""
    dx, dy = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    return [Walk(to=(at[0] - 0.3 * dx, at[1] - 0.3 * dy), speed=speed),
            Walk(to=(at[0] - 0.12 * dx, at[1] - 0.12 * dy), speed=0.7 * speed),
            Walk(to=(at[0] - 0.03 * dx, at[1] - 0.03 * dy), speed=0.4 * speed),
            Walk(to=at, speed=0.15 * speed)]


def _go(start: tuple[float, float], to: tuple[float, float], speed: float) -> list:
    """Walking off from a standstill at ``start`` towards ``to``: the first 0.6 m at rising speed
    (people reach their pace in a step or two), then ``speed``."""
    dx, dy = to[0] - start[0], to[1] - start[1]
    length = math.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    return [Walk(to=(start[0] + 0.2 * ux, start[1] + 0.2 * uy), speed=0.4 * speed),
            Walk(to=(start[0] + 0.6 * ux, start[1] + 0.6 * uy), speed=0.75 * speed), Walk(to=to, speed=speed)]


def _lookalike_crossing() -> Scenario:
    """Issue 19: a person in her clothes crosses ~0.7 m in front of the following robot, between it
    and her (at ~6.5 s, seed 1, lockstep), her box's depth falls by less than the depth-jump limit."""
    robot = (-0.5, -1.0, 0.0)
    return Scenario(
        name="lookalike_crossing", map_name="hall", duration_s=16.0, robot_start=robot,
        description="The target walks east across the hall at 0.8 m/s; a person dressed like her crosses "
                    "from the south about 0.7 m in front of the following robot, between it and her, "
                    "and walks on north.",
        people=(
            _target((1.5, -1.0), robot, [Walk(to=(7.6, -1.0), speed=0.8), Turn(yaw_deg=180.0), Pause(seconds=2.0)]),
            PersonSpec(person_id="lookalike", looks=LOOKALIKE, script=Script(
                start=(4.4, -3.4), start_yaw_deg=90.0, actions=(
                    WaitUntil(time_s=4.6), Walk(to=(4.4, 2.5), speed=1.2), Walk(to=(2.0, 3.3), speed=1.0)))),
        ),
        follow_distance_m=1.2, follow_max_speed=1.2, follow_pursuit=True)


def _bystander_at_the_turn() -> Scenario:
    """Issue 19: a man stands 0.65 m off her route inside the corner where she turns; a robot that
    cuts the corner straight at her drives into him."""
    robot = (-0.5, -1.0, 0.0)
    return Scenario(
        name="bystander_at_the_turn", map_name="hall", duration_s=18.0, robot_start=robot,
        description="The target walks east across the hall at 0.9 m/s and turns left (north) at x = 5; a "
                    "man stands still 0.65 m off her route inside the corner.",
        people=(
            _target((1.5, -1.0), robot, [Walk(to=(5.0, -1.0), speed=0.9), Walk(to=(5.0, 2.8), speed=0.9),
                                         Turn(yaw_deg=-90.0), Pause(seconds=3.0)]),
            PersonSpec(person_id="bystander", looks=PASSER_BY, script=Script(
                start=(4.35, -0.35), start_yaw_deg=-150.0, actions=(Pause(seconds=30.0),))),
        ),
        follow_distance_m=1.2, follow_max_speed=1.2, follow_pursuit=True)


def _corridor_walk() -> Scenario:
    """Issue 19: walking pace, 1.0-1.3 m/s (the base: 1.2 m/s), with stops as walking people stop."""
    robot = (-0.6, -1.0, 0.0)
    return Scenario(
        name="corridor_walk", map_name="hall", duration_s=22.0, robot_start=robot,
        description="The target walks east along the hall at 1.0 m/s, stops, walks on at 1.15 m/s and then "
                    "1.3 m/s (faster than the base), stops, turns north and walks on at 1.0 m/s, stops.",
        people=(_target((1.4, -1.0), robot, [
            *_go((1.4, -1.0), (3.3, -1.0), 1.0), *_stop((3.6, -1.0), 0.0, 1.0), Pause(seconds=1.5),
            *_go((3.6, -1.0), (5.4, -1.0), 1.15), *_stop((8.0, -1.0), 0.0, 1.3), Pause(seconds=1.0), Turn(yaw_deg=90.0),
            *_go((8.0, -1.0), (8.0, 1.7), 1.0), *_stop((8.0, 2.0), 90.0, 1.0), Turn(yaw_deg=-90.0),
            Pause(seconds=3.0)]),),
        follow_distance_m=1.2, follow_max_speed=1.2, follow_pursuit=True)


SCENARIOS = {s.name: s for s in (_turn_and_fast(), _short_disappearance(), _long_disappearance(),
                                 _distractor(), _indoor_route())}
"""The paper's scenarios (``./run demo`` runs them all)."""
EXTRA_SCENARIOS = {s.name: s for s in (_face_to_face(), _lookalike_crossing(), _bystander_at_the_turn(),
                                       _corridor_walk())}
"""Scenarios for tests beyond the paper's, run only by name."""
ALL_SCENARIOS = {**SCENARIOS, **EXTRA_SCENARIOS}


def get_scenario(name: str) -> Scenario:
    try:
        return ALL_SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(ALL_SCENARIOS)}") from None
