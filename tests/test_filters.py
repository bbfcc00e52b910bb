"""Low-pass filters (33)-(34), (40) and the estimator realisation F/(1 − F)."""

from __future__ import annotations

import numpy as np
import pytest

from flexjoint.design import FilterKind, LowPassFilter

W = np.array([0.0, 0.5, 5.0, 33.0, 200.0])


def test_first_order_is_40() -> None:
    f = LowPassFilter(time_constant=0.03)
    np.testing.assert_allclose(f.gain(W), 1 / np.abs(0.03j * W + 1), rtol=1e-12)


@pytest.mark.parametrize("kind", list(FilterKind))
@pytest.mark.parametrize("order", [1, 2, 3, 5])
def test_unity_dc_gain_and_estimator_realisation(kind: FilterKind, order: int) -> None:
    f = LowPassFilter(time_constant=0.02, order=order, kind=kind)
    assert f.gain(0.0) == pytest.approx(1.0, rel=1e-12)  # (34) at ω = 0
    num, den = f.transfer_function()
    A, B, C = f.estimator_realization()
    for w in (0.3, 7.0, 80.0):
        s = 1j * w
        F = np.polyval(num, s) / np.polyval(den, s)
        response = (C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B))[0, 0]
        assert response == pytest.approx(F / (1 - F), rel=1e-9)


def test_butterworth_is_3db_down_at_its_cutoff() -> None:
    f = LowPassFilter(time_constant=0.02, order=4, kind=FilterKind.BUTTERWORTH)
    assert f.gain(50.0) == pytest.approx(2**-0.5, rel=1e-9)


def test_higher_order_filter_runs_in_the_controller() -> None:
    import dataclasses

    import flexjoint

    scenario = flexjoint.load_scenario("paper-position")
    second = dataclasses.replace(
        scenario,
        duration=8.0,
        controller=dataclasses.replace(
            scenario.controller, lowpass=LowPassFilter(time_constant=0.015, order=2)
        ),
    )
    assert second.design.certificate.certified  # ||GF||inf = 0.824 with this filter
    run = flexjoint.simulate(second)
    assert run.controller_states.shape[1] == 10  # 4 tracker + 4 observer + 2 filter
    assert run.ok and abs(run.error[-1]) < 0.02 * np.pi / 2
