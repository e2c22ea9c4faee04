"""Fixtures of the simulator tests."""

from __future__ import annotations

import pytest

from tests.services.sim.sim_studio import Studio


@pytest.fixture(scope="session")
def studio() -> Studio:
    """One renderer for all one-frame scene tests."""
    return Studio()
