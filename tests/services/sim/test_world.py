"""Map files, scenario starts (face enrolment possible), sensor robustness."""

from __future__ import annotations

import cv2
import numpy as np
import pydantic
import pytest

from services.sim.facedetect import yunet_detector
from services.sim.scenarios import SCENARIOS, get_scenario
from services.sim.sensor import Sensor, SensorSettings
from services.sim.simulation import SimSettings, Simulation
from services.sim.world import MAPS_DIR, load_map


@pytest.mark.parametrize("path", sorted(MAPS_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_map_loads(path) -> None:
    world = load_map(path)
    assert world.name == path.stem and world.walls


def test_bad_map_is_refused_with_a_clear_error(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nwalls:\n  - {start: [0, 0], ende: [1, 0]}\n")
    with pytest.raises(pydantic.ValidationError, match="ende"):
        load_map(bad)


def test_unknown_scenario() -> None:
    with pytest.raises(ValueError, match="known"):
        get_scenario("nope")


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario_starts_face_to_face(name: str) -> None:
    """At the start the target faces the robot about 2 m away: its face is detectable (enrolment)."""
    sim = Simulation(get_scenario(name), 1, SimSettings())
    step = list(sim.run(10))[-1]
    box = step.truth.target_box
    assert box is not None and step.truth.visible_fraction > 0.95
    assert 1.5 < step.truth.target_distance_m < 2.6
    detector = yunet_detector(640, 480)
    _, faces = detector.detect(cv2.cvtColor(step.frame.rgb, cv2.COLOR_RGB2BGR))
    assert faces is not None
    fx, fy, fw, fh = faces[0][:4]
    assert box.x <= fx + fw / 2 <= box.x + box.w and box.y <= fy + fh / 2 <= box.y + 0.3 * box.h


def test_sensor_survives_nan_and_inf() -> None:
    rng = np.random.default_rng(0)
    sensor = Sensor(SensorSettings(), 64, 48, rng)
    depth = np.full((48, 64), 2.0, np.float32)
    depth[0, :] = np.nan
    depth[1, :] = np.inf
    depth[2, :] = -1.0
    out = sensor.depth_mm(depth, rng)
    assert out.dtype == np.uint16 and out.shape == (48, 64)
    assert np.all(out[:3] == 0)
    assert np.median(out[10:]) == pytest.approx(2000, abs=10)
