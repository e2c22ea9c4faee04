"""Fixtures shared by the whole suite."""

from __future__ import annotations

import pytest

from shared.settings import free_tcp_port

LOAD_TOLERANT = (
    "load_tolerant: an integration test with no wall-clock goal (its figures are in sim time, or it "
    "has none), so ./run test runs two such tests at a time; the others run one at a time"
)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", LOAD_TOLERANT)


@pytest.fixture
def free_port() -> int:
    return free_tcp_port()
