"""The simulated depth lies on a structured-light sensor's disparity grid."""

from __future__ import annotations

import numpy as np

from services.sim.sensor import Sensor, SensorSettings


def _read(settings: SensorSettings, z_m: float) -> np.ndarray:
    rng = np.random.default_rng(3)
    sensor = Sensor(settings, 64, 48, rng)
    return sensor.depth_mm(np.full((48, 64), z_m, np.float32), rng)


def test_readings_are_on_the_grid_with_steps_growing_as_z_squared() -> None:
    settings = SensorSettings(dropout_probability=0.0)
    for z_m, step_mm in ((1.0, 2.9), (2.0, 11.5), (4.0, 46.0)):
        read = _read(settings, z_m)
        values = np.unique(read[read > 0])
        steps = np.rint(settings.disparity_resolution * 1000.0 / values)
        assert np.all(np.abs(settings.disparity_resolution * 1000.0 / steps - values) <= 0.5), "off the grid"
        assert abs(np.median(np.diff(values)) - step_mm) < 0.25 * step_mm, (z_m, values)
        assert abs(read[read > 0].mean() / 1000.0 - z_m) < 0.01 * z_m


def test_without_the_grid_readings_are_millimetres() -> None:
    read = _read(SensorSettings(disparity_resolution=0.0, dropout_probability=0.0), 2.0)
    assert np.median(np.diff(np.unique(read[read > 0]))) == 1
