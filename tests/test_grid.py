"""The integration step and the output grid: exact fractions, full coverage."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flexjoint import SolverOptions
from flexjoint.solver import MAX_FRACTIONS


@given(
    step=st.floats(min_value=1e-5, max_value=2e-2),
    output_step=st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3]),
    duration=st.floats(min_value=0.05, max_value=2.0),
)
def test_step_is_an_exact_fraction_of_the_output_step(
    step: float, output_step: float, duration: float
) -> None:
    grid = SolverOptions(step=step).grid(output_step, 300.0, duration)
    assert grid.step == pytest.approx(output_step * grid.up / grid.down, rel=1e-12)
    assert grid.step <= step * (1 + 1e-11)  # never coarser than asked
    # and not needlessly fine (unless the output grid is that much finer)
    assert grid.step >= step / 2 or grid.up in (1, MAX_FRACTIONS)
    assert grid.n_steps * grid.step >= grid.n_out * output_step * (1 - 1e-12)
    half, out = grid.half_step_times(), grid.output_times()
    assert half.size == 2 * grid.n_steps + 1 and out.size == grid.n_out + 1
    assert half[-1] >= out[-1] - 1e-12


def test_automatic_step_follows_the_plant_and_signals() -> None:
    """0.05/ω (STEP_RESOLUTION): 10 ms at the presets' ω ≈ 5 rad/s (the spring), 1 ms at
    50 rad/s, 0.5 ms (1/2 of the output step) at 100; 1/3 ms (1/3) at 140 rad/s,
    where 0.05/ω = 0.357 ms."""
    assert SolverOptions().grid(1e-3, 5.0, 20.0).step == pytest.approx(1e-2)
    assert SolverOptions().grid(1e-3, 50.0, 20.0).step == pytest.approx(1e-3)
    grid = SolverOptions().grid(1e-3, 100.0, 20.0)
    assert (grid.up, grid.down, grid.step) == (1, 2, pytest.approx(5e-4))
    assert SolverOptions().grid(1e-3, 140.0, 20.0).step == pytest.approx(1e-3 / 3)


def test_automatic_step_caps_the_fractions_of_a_step() -> None:
    """A coarse step over a fine output grid: at most MAX_FRACTIONS outputs a step."""
    grid = SolverOptions().grid(1e-5, 5.0, 1.0)
    assert grid.up == MAX_FRACTIONS and grid.step == pytest.approx(64e-5)
