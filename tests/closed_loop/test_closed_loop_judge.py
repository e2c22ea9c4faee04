"""The judge of the closed-loop tests on scripted streams: it must see what it claims to see.

No processes: the streams are built here, one frame every 1/30 s (receive time = sim time).
"""

from __future__ import annotations

import math

from shared.schemas import (
    Box,
    GroundTruth,
    PersonState,
    Reacquired,
    RobotPose,
    TargetTrack,
    VelocityCommand,
)
from tests.closed_loop.analysis import (
    absences,
    following_non_target,
    frames_in_view,
    judge_absences,
    reacquired_after_face,
)
from tests.closed_loop.graph import Streams
from tests.closed_loop.image_boxes import face_in_image, person_box
from tests.closed_loop.timeline import around

DT = 1.0 / 30.0
ROBOT = RobotPose(stamp_ns=0, seq=0, x=0.0, y=0.0, yaw=0.0, source="truth")


def truth(i: int, target_visible: float, target_yaw: float = math.pi,
          other_at: tuple[float, float] | None = None) -> GroundTruth:
    """Target 2 m ahead (facing the robot by default); optionally another person at ``other_at``."""
    people = [PersonState(person_id="target", x=2.0, y=0.0, yaw=target_yaw, is_target=True)]
    if other_at is not None:
        people.append(PersonState(person_id="lookalike", x=other_at[0], y=other_at[1], yaw=math.pi, is_target=False))
    box = person_box(people[0], 0.0, 0.0, 0.0)
    assert box is not None
    return GroundTruth(stamp_ns=round(i * DT * 1e9), seq=i, frame_seq=i,
                       target_box=box[0] if target_visible > 0.0 else None, visible_fraction=target_visible,
                       target_distance_m=2.0, people=tuple(people), robot=ROBOT)


def track(i: int, box: Box, pl: int = 0, depth: float = 2.0) -> TargetTrack:
    return TargetTrack(stamp_ns=round(i * DT * 1e9), seq=i, frame_seq=i, track_id=0, box=box, center=box.center,
                       depth_m=depth, psr=20.0, psr_aver=20.0, pl=pl, learned=pl == 0, latency_ms=10.0)


def command(i: int, linear: float, reason: str) -> VelocityCommand:
    return VelocityCommand(stamp_ns=round(i * DT * 1e9), seq=i, linear=linear, angular=0.0, reason=reason)


def scripted(visible: list[float], stop_lag: int, resume_lag: int | None, other: bool = False) -> Streams:
    """The target is visible per ``visible``; the robot stops ``stop_lag`` frames after it is
    gone and follows again ``resume_lag`` frames after it is back (None: never)."""
    streams = Streams()
    gone_at = next(i for i, v in enumerate(visible) if v == 0.0)
    back_at = next(i for i, v in enumerate(visible) if i > gone_at and v > 0.5)
    for i, v in enumerate(visible):
        g = truth(i, v, other_at=(2.2, 0.0) if other else None)
        t = i * DT
        streams.truth.append((t, g))
        tracked = track(i, g.target_box if g.target_box is not None else Box(x=10, y=10, w=50, h=100),
                        pl=0 if v > 0.5 else 1)
        streams.tracks.append((t + 0.01, tracked))
        lost = gone_at + stop_lag <= i < back_at + (10**6 if resume_lag is None else resume_lag)
        streams.commands.append((t + 0.02, command(i, 0.0, "stopped-lost") if lost else command(i, 0.5, "following")))
    return streams


VISIBLE = [1.0] * 60 + [0.0] * 45 + [1.0] * 120   # gone at frame 60 (2.0 s), back at frame 105 (3.5 s)


def test_a_disappearance_and_its_return_are_found_with_the_face() -> None:
    streams = scripted(VISIBLE, stop_lag=3, resume_lag=30)
    (absence,) = absences(streams.truth)
    assert math.isclose(absence.vanished_s, 2.0, abs_tol=1e-6)
    assert math.isclose(absence.returned_s, 3.5, abs_tol=1e-6)
    assert math.isclose(absence.face_back_s, 3.5, abs_tol=1e-6)   # facing the robot, 2 m away


def test_delays_are_measured_and_a_late_stop_shows() -> None:
    quick, = judge_absences(scripted(VISIBLE, stop_lag=3, resume_lag=30))
    assert math.isclose(quick.stop_after_vanish_s, 3 * DT, abs_tol=1e-6)
    assert math.isclose(quick.follow_after_return_s, 30 * DT, abs_tol=1e-6)
    assert quick.moving_while_gone_s == 0.0
    late, = judge_absences(scripted(VISIBLE, stop_lag=25, resume_lag=None))
    assert late.stop_after_vanish_s > 0.5 and late.follow_after_return_s is None
    assert late.moving_while_gone_s > 0.2   # still driving 0.5 s after the target vanished


def _searching_while_gone(streams: Streams, linear: float, reason: str = "searching", first: int = 63 + 30) -> Streams:
    """The same run with the commands from frame ``first`` (default 1 s after the stop) to the
    return replaced by a ``reason`` command turning at 0.8 rad/s with ``linear``."""
    commands = []
    for w, c in streams.commands:
        if first <= c.seq < 105:
            c = c.model_copy(update={"linear": linear, "angular": 0.8, "reason": reason})
        commands.append((w, c))
    streams.commands = commands
    return streams


def test_a_search_turn_in_place_is_not_driving_on_but_a_search_that_drives_is() -> None:
    turning, = judge_absences(_searching_while_gone(scripted(VISIBLE, stop_lag=3, resume_lag=30), 0.0))
    assert math.isclose(turning.stop_after_vanish_s, 3 * DT, abs_tol=1e-6)   # the stop came first
    assert turning.moving_while_gone_s == 0.0
    driving, = judge_absences(_searching_while_gone(scripted(VISIBLE, stop_lag=3, resume_lag=30), 0.2))
    assert driving.moving_while_gone_s > 0.3


def test_a_slow_recovery_drive_after_the_stop_is_not_driving_on_but_a_fast_or_early_one_is() -> None:
    slow, = judge_absences(_searching_while_gone(scripted(VISIBLE, stop_lag=3, resume_lag=30), 0.25, "recovering"))
    assert math.isclose(slow.stop_after_vanish_s, 3 * DT, abs_tol=1e-6)   # the stop came first
    assert slow.moving_while_gone_s == 0.0 and slow.recovering_while_gone_s > 0.3
    fast, = judge_absences(_searching_while_gone(scripted(VISIBLE, stop_lag=3, resume_lag=30), 0.6, "recovering"))
    assert fast.moving_while_gone_s > 0.3 and fast.recovering_while_gone_s == 0.0
    # a recovery instead of the stop: the stop after vanishing is late (never, here)
    early, = judge_absences(_searching_while_gone(scripted(VISIBLE, stop_lag=3, resume_lag=30), 0.25, "recovering",
                                                  first=60))
    assert early.stop_after_vanish_s is None or early.stop_after_vanish_s > 0.5


def test_no_face_no_face_return() -> None:
    streams = scripted(VISIBLE, stop_lag=3, resume_lag=30)
    streams.truth = [(t, g.model_copy(update={"people": (g.people[0].model_copy(update={"yaw": 0.0}),)}))
                     for t, g in streams.truth]          # the target shows its back all along
    (absence,) = absences(streams.truth)
    assert absence.returned_s is not None and absence.face_back_s is None


def test_a_face_cut_by_the_image_border_is_no_face_return() -> None:
    """The robot looks 30 deg to the left of the target 2 m ahead: the target is in view at the
    right edge, facing the robot, but the head is not wholly inside the image."""
    streams = scripted(VISIBLE, stop_lag=3, resume_lag=30)
    turned = ROBOT.model_copy(update={"yaw": math.radians(30.0)})
    assert person_box(streams.truth[0][1].people[0], 0.0, 0.0, turned.yaw) is not None   # still in view
    assert not face_in_image(streams.truth[0][1].people[0], 0.0, 0.0, turned.yaw)
    assert face_in_image(streams.truth[0][1].people[0], 0.0, 0.0, math.radians(20.0))
    streams.truth = [(t, g.model_copy(update={"robot": turned})) for t, g in streams.truth]
    (absence,) = absences(streams.truth)
    assert absence.returned_s is not None and absence.face_back_s is None


def test_following_a_person_who_is_not_the_target_is_caught() -> None:
    streams = scripted(VISIBLE, stop_lag=3, resume_lag=30, other=True)
    assert frames_in_view(streams, "lookalike") > 0
    assert following_non_target(streams).seconds == 0.0          # the tracks are on the target
    lookalike = next(p for p in streams.truth[70][1].people if not p.is_target)
    box, depth = person_box(lookalike.model_copy(update={"x": 3.0, "y": 1.0}), 0.0, 0.0, 0.0)
    for k in range(70, 100):  # while the target is gone, the box sits on someone at (3, 1) and the robot drives
        _, g = streams.truth[k]
        moved = g.model_copy(update={"people": (g.people[0], lookalike.model_copy(update={"x": 3.0, "y": 1.0}))})
        streams.truth[k] = (streams.truth[k][0], moved)
        streams.tracks[k] = (streams.tracks[k][0], track(k, box, pl=0, depth=depth))
        streams.commands[k] = (streams.commands[k][0], command(k, 0.5, "following"))
    wrong = following_non_target(streams)
    assert math.isclose(wrong.seconds, 30 * DT, rel_tol=0.05), wrong


def reacquired(i: int, box: Box) -> Reacquired:
    return Reacquired(stamp_ns=round(i * DT * 1e9), seq=i, frame_seq=i, box=box, face_box=box,
                      similarity=0.8, depth_m=2.0)


def test_reacquired_delay_counts_from_the_face_and_only_on_the_target() -> None:
    streams = scripted(VISIBLE, stop_lag=3, resume_lag=30)
    (absence,) = absences(streams.truth)
    assert reacquired_after_face(streams, absence) is None            # re-id never answered
    elsewhere = Box(x=0, y=0, w=40, h=40)                              # a box off the target ...
    streams.reacquired.append((110 * DT + 0.02, reacquired(110, elsewhere)))
    assert reacquired_after_face(streams, absence) is None            # ... does not count
    streams.reacquired.append((140 * DT + 0.02, reacquired(140, streams.truth[140][1].target_box)))
    assert math.isclose(reacquired_after_face(streams, absence), 35 * DT, abs_tol=1e-6)


def test_the_failure_timeline_shows_each_frame_around_the_disappearance() -> None:
    """What a failing scenario test prints: every 2nd frame from 1 s before to 3 s after."""
    text = around(scripted(VISIBLE, stop_lag=3, resume_lag=30), vanished_s=2.0)
    title, *frames = text.splitlines()
    assert title.startswith("--- frames 1.00-5.00 s (vanished at 2.00 s)")
    assert len(frames) == 61                                   # frames 30-150, every 2nd
    assert "PL 0" in frames[0] and "on target" in frames[0] and "following" in frames[0]
    assert "PL 1" in frames[20] and "stopped-lost" in frames[20]   # frame 70: gone and stopped
