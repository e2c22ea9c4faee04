"""Rendered people for the body re-identification tests: the simulator's bodies, clothes and depth
camera, people placed by hand in the hall in front of a robot at the origin looking along +x."""

from __future__ import annotations

import math

import numpy as np

from services.reid.bodyseg import depth_in_metres
from services.sim.body import Appearance, Dresser, body_parts
from services.sim.camera_view import CameraSettings
from services.sim.renderer import PersonToDraw, Renderer
from services.sim.scenarios import get_scenario
from services.sim.sensor import Sensor, SensorSettings
from services.sim.walking import BodyState
from services.sim.world import load_map
from shared.geometry import kinect_intrinsics
from shared.schemas import RGBDFrame

Placed = tuple[Appearance, float, float, float]
"""Looks, x, y (m), yaw (deg): a person standing in the hall."""


def looks(scenario: str, person_id: str) -> Appearance:
    return next(p.looks for p in get_scenario(scenario).people if p.person_id == person_id)


class PeopleStudio:
    def __init__(self, seed: int = 3) -> None:
        self.rng = np.random.default_rng(seed)
        self.camera = CameraSettings()
        self.renderer = Renderer(load_map("hall"), self.camera, self.rng)
        self.sensor = Sensor(SensorSettings(), self.camera.width, self.camera.height, self.rng)
        self._dressers: dict[str, Dresser] = {}

    def _dresser(self, appearance: Appearance) -> Dresser:
        key = appearance.model_dump_json()
        if key not in self._dressers:
            self._dressers[key] = Dresser(appearance, self.rng)
        return self._dressers[key]

    def frame(self, people: list[Placed], seq: int = 0, gait: float = 0.0) -> RGBDFrame:
        drawn = [PersonToDraw(i, body_parts(BodyState(x, y, math.radians(yaw), gait, 1.0 if gait else 0.0, 0.0),
                                            self._dresser(a)), i == 0)
                 for i, (a, x, y, yaw) in enumerate(people)]
        buf, _ = self.renderer.render(0.0, 0.0, 0.0, drawn)
        return RGBDFrame(stamp_ns=seq * 33_333_333, seq=seq, intrinsics=kinect_intrinsics(),
                         rgb=self.sensor.colour(buf.rgb, self.rng), depth=self.sensor.depth_mm(buf.depth, self.rng))


def depth_m(frame: RGBDFrame) -> np.ndarray:
    metres = depth_in_metres(frame.depth, frame.intrinsics.depth_scale)
    assert metres is not None
    return metres
