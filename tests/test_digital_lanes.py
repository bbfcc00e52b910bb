"""The single link's digital batch runs its plants in lanes: each row equals the run.

:mod:`flexjoint.sim.sampled_lanes_kernel` advances eight runs at once; each lane does a
single run's operations in its order, so a batch row must equal the single digital run
of its plant (:func:`flexjoint.sim.dispatch.simulate_plant`, the scalar
:func:`~flexjoint.sim.sampled_kernel.run_sampled`) bit for bit: the reference is that
other kernel, and the comparison is exact, whatever the machine's rounding, since
both do the same IEEE operations in the same order. Each case switches on what the
loop can do: the rate limit, the actuator lag, both anti-windup rules, the delay, the
DC-motor drive, Coulomb friction (four plant steps a sample), lost and corrupt
readings, disturbances per run, a run that diverges beside runs that do not, and a
last group of fewer than eight runs.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from typing import Any

import numpy as np
import pytest

from flexjoint.errors import ParameterError
from flexjoint.model.disturbance import Constant, Sum
from flexjoint.model.params import PlantParameters
from flexjoint.scenario_toml import scenario_from_mapping
from flexjoint.sim.dispatch import simulate_batch, simulate_plant

SENSOR = {"counts_per_revolution": 4096, "noise_std": 2e-4, "dropout_probability": 0.01,
          "corrupt_probability": 0.005, "seed": 3}
CASES: dict[str, tuple[str, dict[str, dict[str, Any]], tuple[str, ...]]] = {
    "limits, lag, conditional": ("position-4096", {
        "actuator": {"torque_limit": 22.0, "rate_limit": 300.0, "time_constant": 0.004},
        "controller": {"anti_windup": "conditional"}, "sensor": SENSOR},
        ("limited", "held_q", "held_theta")),
    "applied input, no delay": ("position-4096", {
        "actuator": {"torque_limit": 22.0},
        "controller": {"anti_windup": "applied-input", "computation_delay": False}},
        ("limited",)),
    "tracker and converter": ("paper-position", {
        "controller": {"sample_time": 0.001, "allow_uncertified": True}}, ()),
    "drive and friction": ("quanser-rotflex", {
        "friction": {"b_link": 0.01, "coulomb_link": 0.02, "coulomb_motor": 0.01,
                     "width": 0.05}}, ()),
}  # fmt: skip
"""Each case: a preset, what it changes, and the events its runs must count (so that the
case exercises the limiter and the replaced readings it is named for)."""


def _scenario(name: str, duration: float = 2.0, **tables: dict[str, Any]):
    text = resources.files("flexjoint.scenarios").joinpath(f"{name}.toml").read_text("utf-8")
    data = tomllib.loads(text)
    data["duration"] = duration
    for key, table in tables.items():
        data[key] = {**data.get(key, {}), **table}
    return scenario_from_mapping(data, source=name)


def _plants(nominal: PlantParameters, count: int) -> list[PlantParameters]:
    """``count`` plants across ±20 % of the nominal one (a last group of 3 lanes)."""
    scale = np.linspace(0.8, 1.2, count)
    return [dataclasses.replace(nominal, m=nominal.m * s, K=nominal.K * scale[-1 - i],
                                I=nominal.I * (2.0 - s)) for i, s in enumerate(scale)]  # fmt: skip


def _assert_rows_equal(scenario, plants, disturbances=None, events=()) -> None:
    batch = simulate_batch(scenario, plants, disturbances, record_step=scenario.sample_time)
    for i, plant in enumerate(plants):
        own = scenario if disturbances is None else dataclasses.replace(
            scenario, disturbances=disturbances[i])  # fmt: skip
        single = simulate_plant(own, plant)
        assert all(single.events[name] > 0 for name in events), single.events
        rows = int(batch.n_valid[i])
        assert rows == single.t.size  # where a run stops, too
        assert batch.ok[i] == single.ok
        for mine, theirs in ((batch.q, single.q), (batch.theta, single.theta),
                             (batch.tau, single.tau)):  # fmt: skip
            np.testing.assert_array_equal(mine[i, :rows], theirs[:rows])


@pytest.mark.parametrize("case", sorted(CASES))
def test_batch_rows_equal_single_runs_bit_for_bit(case: str) -> None:
    name, tables, events = CASES[case]
    scenario = _scenario(name, **tables)
    _assert_rows_equal(scenario, _plants(scenario.nominal, 11), events=events)


def test_disturbances_per_run_and_a_diverging_run() -> None:
    # a spring too soft to carry the link: the motor runs away under the saturated
    # torque and passes the state bound, which the other runs stay well inside
    scenario = _scenario("position-4096", duration=3.0, solver={"state_bound": 30.0})
    plants = _plants(scenario.nominal, 9)
    plants[4] = dataclasses.replace(plants[4], K=0.001 * plants[4].K)
    base = scenario.disturbances
    disturbances = [dataclasses.replace(base, link=Sum((base.link, Constant(0.2 * i))))
                    for i in range(len(plants))]  # fmt: skip
    batch = simulate_batch(scenario, plants, disturbances, record_step=scenario.sample_time)
    assert not batch.ok[4] and batch.ok.sum() == len(plants) - 1  # the case is exercised
    _assert_rows_equal(scenario, plants, disturbances)


def test_a_batch_beyond_the_memory_budget_is_refused_before_it_runs(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # 0.01 GiB: three recorded series of 40 runs over 20 s at 1 kHz are 0.018 GiB
    monkeypatch.setenv("FLEXJOINT_MAX_MEMORY_GB", "0.01")
    scenario = _scenario("position-4096", duration=20.0)
    with pytest.raises(ParameterError, match=r"40 runs of 20 s .* change duration or the number"):
        simulate_batch(scenario, _plants(scenario.nominal, 40), record_step=1e-3)
    # the loop's own tables (readings, the controller's drive) are checked per call too
    monkeypatch.setenv("FLEXJOINT_MAX_MEMORY_GB", "0.002")
    with pytest.raises(ParameterError, match=r"digital loop at Ts = 0.001 s .* sample_time"):
        simulate_batch(scenario, _plants(scenario.nominal, 2), record_step=1e-3)


def test_rows_recorded_every_fifth_sample_are_the_single_runs_samples() -> None:
    scenario = _scenario("position-4096", duration=3.0, solver={"state_bound": 30.0})
    plants = _plants(scenario.nominal, 3)
    plants[1] = dataclasses.replace(plants[1], K=0.001 * plants[1].K)
    batch = simulate_batch(scenario, plants, record_step=5 * scenario.sample_time)
    assert not batch.ok[1] and batch.ok[0] and batch.ok[2]  # one stops early
    for i, plant in enumerate(plants):
        single = simulate_plant(scenario, plant)
        rows = int(batch.n_valid[i])
        assert rows == (single.t.size - 1) // 5 + 1  # the samples 0, 5, 10, … it reached
        np.testing.assert_array_equal(batch.q[i, :rows], single.q[::5][:rows])
        np.testing.assert_array_equal(batch.tau[i, :rows], single.tau[::5][:rows])
