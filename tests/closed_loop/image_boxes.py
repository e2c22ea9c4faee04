"""Where people are in the robot's image, from the simulator's truth (pure geometry).

Used to judge a closed-loop run (``tests.closed_loop.analysis``): a track lies *on the target*
when its centre is inside the target's ground-truth box, and *on another person* when at least
half of its box covers that person's projected box and its depth agrees with theirs, or when the
report's back-projection (``lab.report.metrics.track_subject``) puts it on them.
"""

from __future__ import annotations

import math

import numpy as np

from lab.report.metrics import DEFAULT_METRIC_SETTINGS, track_subject
from shared.geometry import CameraMount, PlanarPoint, base_to_camera, kinect_intrinsics, map_to_robot, project
from shared.schemas import Box, GroundTruth, PersonState, TargetTrack

PERSON_HALF_WIDTH_M = 0.22
PERSON_HEIGHT_M = 1.72
DEPTH_AGREEMENT_M = 0.75
HEAD_HEIGHT_M = 1.6
HEAD_HALF_WIDTH_M = 0.09
HEAD_HALF_HEIGHT_M = 0.12
INTRINSICS = kinect_intrinsics()
MOUNT = CameraMount()


def _upright_rectangle(axis: PlanarPoint, half_width_m: float,
                       heights_m: tuple[float, float]) -> np.ndarray | None:
    """Image points (4 x 2) of an upright rectangle on a body axis (robot frame), ``half_width_m``
    to each side across the line of sight, between the two heights; None when it is not in
    front of the camera."""
    sight = math.hypot(axis.x - MOUNT.forward_m, axis.y - MOUNT.left_m)
    if sight < 0.2:
        return None
    across = (-(axis.y - MOUNT.left_m) / sight, (axis.x - MOUNT.forward_m) / sight)
    corners = [(axis.x + side * half_width_m * across[0], axis.y + side * half_width_m * across[1], z)
               for side in (-1.0, 1.0) for z in heights_m]
    optical = base_to_camera(np.array(corners), MOUNT)
    if (optical[:, 2] <= 0.1).any():
        return None
    return project(optical, INTRINSICS)


def person_box(person: PersonState, robot_x: float, robot_y: float, robot_yaw: float) -> tuple[Box, float] | None:
    """Approximate image box of a person (a column ``2 * PERSON_HALF_WIDTH_M`` wide across the
    line of sight and ``PERSON_HEIGHT_M`` tall on their body axis) and its camera depth."""
    axis = map_to_robot(PlanarPoint(person.x, person.y), robot_x, robot_y, robot_yaw)
    uv = _upright_rectangle(axis, PERSON_HALF_WIDTH_M, (0.0, PERSON_HEIGHT_M))
    if uv is None:
        return None
    x0, y0 = np.clip(uv.min(axis=0), 0, (INTRINSICS.width, INTRINSICS.height))
    x1, y1 = np.clip(uv.max(axis=0), 0, (INTRINSICS.width, INTRINSICS.height))
    if x1 - x0 < 1 or y1 - y0 < 1:
        return None
    depth = float(base_to_camera(np.array([[axis.x, axis.y, 1.2]]), MOUNT)[0, 2])
    return Box(x=float(x0), y=float(y0), w=float(x1 - x0), h=float(y1 - y0)), depth


def face_in_image(person: PersonState, robot_x: float, robot_y: float, robot_yaw: float) -> bool:
    """The person's head (``HEAD_HALF_WIDTH_M`` across the line of sight, ``HEAD_HALF_HEIGHT_M``
    about ``HEAD_HEIGHT_M``) projects wholly inside the image: a face cut by the image border
    gives the detector and the embedding too little to recognise."""
    heights = (HEAD_HEIGHT_M - HEAD_HALF_HEIGHT_M, HEAD_HEIGHT_M + HEAD_HALF_HEIGHT_M)
    axis = map_to_robot(PlanarPoint(person.x, person.y), robot_x, robot_y, robot_yaw)
    uv = _upright_rectangle(axis, HEAD_HALF_WIDTH_M, heights)
    if uv is None:
        return False
    inside = (uv >= 0).all(axis=1) & (uv[:, 0] <= INTRINSICS.width) & (uv[:, 1] <= INTRINSICS.height)
    return bool(inside.all())


def covered_share(box: Box, other: Box) -> float:
    """Share of ``box``'s area that ``other`` covers."""
    ix = max(0.0, min(box.x + box.w, other.x + other.w) - max(box.x, other.x))
    iy = max(0.0, min(box.y + box.h, other.y + other.h) - max(box.y, other.y))
    return ix * iy / (box.w * box.h)


def on_target(point: tuple[float, float], truth: GroundTruth | None) -> bool:
    """The image point lies inside the target's ground-truth box."""
    box = None if truth is None else truth.target_box
    if box is None:
        return False
    u, v = point
    return box.x <= u <= box.x + box.w and box.y <= v <= box.y + box.h


def track_on_target(track: TargetTrack, truth: GroundTruth) -> bool:
    return on_target(track.center, truth)


def track_on_other_person(track: TargetTrack, truth: GroundTruth) -> str | None:
    """The id of the non-target person the track lies mostly on, or None."""
    if truth.robot is None:
        return None
    mostly_on_target = truth.target_box is not None and covered_share(track.box, truth.target_box) >= 0.5
    r = truth.robot
    for person in truth.people:
        if person.is_target:
            continue
        projected = person_box(person, r.x, r.y, r.yaw)
        if projected is None:
            continue
        box, depth = projected
        depth_agrees = track.depth_m <= 0 or abs(track.depth_m - depth) <= DEPTH_AGREEMENT_M
        if not mostly_on_target and covered_share(track.box, box) >= 0.5 and depth_agrees:
            return person.person_id
    if not track_on_target(track, truth) and track_subject(track, truth, DEFAULT_METRIC_SETTINGS) == "other":
        return "someone (back-projection)"
    return None
