"""Helpers of the simulator tests: a renderer on the hall map and one-frame scenes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sim.body import Dresser, Part, body_parts
from services.sim.camera_view import CameraSettings, CameraView
from services.sim.groundtruth import target_truth
from services.sim.raster import Buffers
from services.sim.renderer import PersonToDraw, Renderer
from services.sim.scenarios import get_scenario
from services.sim.sensor import Sensor, SensorSettings
from services.sim.simulation import SimSettings
from services.sim.walking import BodyState
from services.sim.world import load_map
from shared.schemas import Box


@dataclass
class Shot:
    """One rendered frame of a hand-placed scene."""

    rgb: np.ndarray
    depth_mm: np.ndarray
    buffers: Buffers
    view: CameraView
    target_parts: list[Part]
    box: Box | None
    visible: float
    distance: float | None


class Studio:
    """Places people in the hall in front of a robot at the origin looking along +x."""

    def __init__(self) -> None:
        rng = np.random.default_rng(7)
        self.camera = CameraSettings()
        self.renderer = Renderer(load_map("hall"), self.camera, rng)
        self.sensor = Sensor(SensorSettings(), self.camera.width, self.camera.height, rng)
        looks = {p.person_id: p.looks for p in get_scenario("distractor").people}
        self.target = Dresser(looks["target"], rng)
        self.other = Dresser(looks["lookalike"], rng)   # dressed like the target, another face
        self.rng = rng

    def shoot(self, target_xy: tuple[float, float], target_yaw_deg: float = 180.0,
              others: tuple[tuple[float, float, float], ...] = (), robot: tuple[float, float, float] = (0.0, 0.0, 0.0),
              squat: float = 0.0, lookalike_as_target: bool = False) -> Shot:
        state = BodyState(target_xy[0], target_xy[1], math.radians(target_yaw_deg), 0.0, 0.0, squat)
        dresser = self.other if lookalike_as_target else self.target
        people = [PersonToDraw(0, body_parts(state, dresser), True)]
        for i, (x, y, yaw) in enumerate(others, start=1):
            people.append(PersonToDraw(i, body_parts(BodyState(x, y, math.radians(yaw), 0.0, 0.0, 0.0), self.other),
                                       False))
        buf, view = self.renderer.render(robot[0], robot[1], math.radians(robot[2]), people)
        chest = np.array([target_xy[0], target_xy[1], 1.25 * (1.0 - 0.35 * squat)])
        box, visible, distance, _ = target_truth(view, buf, people[0].parts, 0, chest)
        return Shot(self.sensor.colour(buf.rgb, self.rng), self.sensor.depth_mm(buf.depth, self.rng), buf, view,
                    people[0].parts, box, visible, distance)

    def camera_x(self) -> float:
        """x of the optical centre of the robot at the origin (the camera sits ahead of the base)."""
        return self.camera.mount_forward_m


def mask_box(mask: np.ndarray) -> Box:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return Box(x=float(cols[0]), y=float(rows[0]), w=float(cols[-1] - cols[0] + 1), h=float(rows[-1] - rows[0] + 1))


LOW_RES = SimSettings(camera=CameraSettings(width=160, height=120, fx=143.75, fy=143.75, cx=79.5, cy=59.5))
"""Same geometry at 1/16 of the pixels, for tests that need the truth of many frames, not detail."""
