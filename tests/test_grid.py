"""The fine grid holds both the RK4 half steps and the output samples."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from flexjoint.sim import SolverOptions


@given(
    step=st.floats(min_value=1e-5, max_value=2e-2),
    output_step=st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3]),
    duration=st.floats(min_value=0.05, max_value=2.0),
)
def test_half_steps_and_outputs_lie_on_the_fine_grid(
    step: float, output_step: float, duration: float
) -> None:
    grid = SolverOptions(step=step).grid(output_step, 300.0, duration)
    assert grid.half_stride >= 1 and grid.out_stride >= 1
    fine = grid.fine_times()
    half = fine[:: grid.half_stride][: 2 * grid.n_steps + 1]
    out = fine[:: grid.out_stride][: grid.n_out + 1]
    assert half.size == 2 * grid.n_steps + 1 and out.size == grid.n_out + 1
    np.testing.assert_allclose(half, np.arange(half.size) * grid.step / 2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out, np.arange(out.size) * output_step, rtol=1e-12, atol=1e-15)
    assert grid.n_steps * grid.step >= grid.n_out * output_step * (1 - 1e-12)
