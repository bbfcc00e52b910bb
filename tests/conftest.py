"""Shared fixtures: the paper presets and their (cached) simulations."""

from __future__ import annotations

import numpy as np
import pytest
from independent_solver import POSITION, TRACKING, solve

import flexjoint


@pytest.fixture(scope="session")
def position() -> flexjoint.Scenario:
    return flexjoint.load_scenario("paper-position")


@pytest.fixture(scope="session")
def tracking() -> flexjoint.Scenario:
    return flexjoint.load_scenario("paper-tracking")


@pytest.fixture(scope="session")
def position_run(position: flexjoint.Scenario) -> flexjoint.SimulationResult:
    return flexjoint.simulate(position)


@pytest.fixture(scope="session")
def tracking_run(tracking: flexjoint.Scenario) -> flexjoint.SimulationResult:
    return flexjoint.simulate(tracking)


@pytest.fixture(scope="session")
def position_reference() -> tuple[np.ndarray, np.ndarray]:
    """The independent DOP853 closed loop of the position preset over 20 s (about 1 s)."""
    return solve(POSITION, 20.0)


@pytest.fixture(scope="session")
def tracking_reference() -> tuple[np.ndarray, np.ndarray]:
    """The same for the tracking preset over its first 3 s (γ = 1000 makes it slow)."""
    return solve(TRACKING, 3.0)
