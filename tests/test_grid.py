"""The RK4 step and the output grid: exact fractions, full coverage."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flexjoint import SolverOptions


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
    assert grid.step >= step / 2 or grid.up == 1  # and not needlessly fine
    assert grid.n_steps * grid.step >= grid.n_out * output_step * (1 - 1e-12)
    half, out = grid.half_step_times(), grid.output_times()
    assert half.size == 2 * grid.n_steps + 1 and out.size == grid.n_out + 1
    assert half[-1] >= out[-1] - 1e-12


def test_automatic_step_on_the_presets() -> None:
    """1/λ: 10/3 ms at λ = 300 (largest up/down ≤ 3.33 with down ≤ 8); 1 ms at 1000;
    0.5 ms (1/2 of the output step) at 2000."""
    assert SolverOptions().grid(1e-3, 300.0, 20.0).step == pytest.approx(1e-2 / 3)
    assert SolverOptions().grid(1e-3, 1000.0, 20.0).step == pytest.approx(1e-3)
    grid = SolverOptions().grid(1e-3, 2000.0, 20.0)
    assert (grid.up, grid.down, grid.step) == (1, 2, pytest.approx(5e-4))
