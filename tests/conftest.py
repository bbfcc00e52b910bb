"""Shared fixtures: the paper presets and their (cached) simulations."""

from __future__ import annotations

import pytest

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
