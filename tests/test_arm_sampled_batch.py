"""The compiled, threaded batch of an arm's digital loop: each row is its arm's single
run bit for bit (the same compiled sample loop per lane), encoders and all."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexjoint
from flexjoint.errors import ParameterError
from flexjoint.sim.arm_sampled import _substeps, simulate_arm_sampled, simulate_arm_sampled_batch
from flexjoint.sim.parts import RunOptions


def drawn_arm(scenario: flexjoint.Scenario, fractions: dict) -> flexjoint.ArmParameters:
    """The scenario's arm with the relative changes ``{(key, joint index): u}``."""
    return scenario.arm_box.plant(
        scenario.arm, {f"{key}_{i + 1}": u for (key, i), u in fractions.items()})


def test_batch_rows_equal_single_runs_on_encoders() -> None:
    scenario = flexjoint.load_scenario("two-link-4096")
    digital = flexjoint.digital_controller(scenario)
    # stiff springs on light rotors (a mode of 59 rad/s against 22) need two plant steps a
    # sample: the batch runs them as their own group
    stiff = {("stiffness", 0): 4.0, ("stiffness", 1): 4.0, ("rotor_inertia", 0): -0.5,
             ("rotor_inertia", 1): -0.5}
    arms = [drawn_arm(scenario, fractions)
            for fractions in ({("mass", 1): 0.2}, stiff, {}, {("stiffness", 0): -0.2})]
    steps = {_substeps(arm, digital.sample_time) for arm in arms}
    assert len(steps) > 1
    options = RunOptions(0.5)
    batch = simulate_arm_sampled_batch(arms, digital, scenario.joint_disturbances,
                                       scenario.initial_states, options, sensor=scenario.sensor)
    for r, arm in enumerate(arms):
        single = simulate_arm_sampled(arm, digital, scenario.joint_disturbances,
                                      scenario.initial_states, options, sensor=scenario.sensor)
        assert batch.n_valid[r] == single.t.size and batch.statuses[r] is single.status
        np.testing.assert_array_equal(batch.q[r], single.q)
        np.testing.assert_array_equal(batch.theta[r], single.theta)
        np.testing.assert_array_equal(batch.tau[r], single.tau)


def test_a_diverging_row_stops_alone() -> None:
    # at 8 ms the sampled loop cannot work (tests/test_arm_control.py): forced, the run
    # diverges; the batch row stops where the single run stops, its neighbour runs on
    from flexjoint.control.discretize import Discretization
    from flexjoint.sim.arm_digital_build import arm_digital_controller

    scenario = flexjoint.load_scenario("two-link-position")
    forced = arm_digital_controller(scenario, 8e-3, Discretization.FOH, allow_unworkable=True)
    quiet = [flexjoint.Disturbances()] * 2
    options = RunOptions(scenario.duration)
    single = simulate_arm_sampled(scenario.arm, forced, quiet, scenario.initial_states,
                                  options)
    assert not single.ok
    batch = simulate_arm_sampled_batch([scenario.arm] * 2, forced, quiet,
                                       scenario.initial_states, options)
    assert batch.statuses == (single.status,) * 2
    assert batch.messages == (single.message,) * 2
    assert list(batch.n_valid) == [single.t.size] * 2
    np.testing.assert_array_equal(batch.q[0, : single.t.size], single.q)


def test_bad_batches_are_refused() -> None:
    scenario = flexjoint.load_scenario("two-link-4096")
    digital = flexjoint.digital_controller(scenario)
    with pytest.raises(ParameterError, match="at least one arm"):
        simulate_arm_sampled_batch([], digital, scenario.joint_disturbances,
                                   scenario.initial_states, RunOptions(0.1))
    heavier = dataclasses.replace(scenario.arm, g=1.6)
    with pytest.raises(ParameterError, match="same g"):
        simulate_arm_sampled_batch([scenario.arm, heavier], digital, scenario.joint_disturbances,
                                   scenario.initial_states, RunOptions(0.1))


def test_a_run_reads_the_references_its_controller_tabulates_and_keeps_them() -> None:
    """The result's reference is the table the controller read (the C export's
    arithmetic, :mod:`flexjoint.control.reference_form`), the per-sample ``step()``
    reads the same values, and a second run, which finds the table kept, repeats the
    first to the bit."""
    scenario = flexjoint.load_scenario("two-link-4096")
    digital = flexjoint.digital_controller(scenario)
    options = RunOptions(0.3)
    runs = [simulate_arm_sampled(scenario.true_arm, digital, scenario.joint_disturbances,
                                 scenario.initial_states, options) for _ in range(2)]  # fmt: skip
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].reference, runs[1].reference)
    samples = runs[0].t.size
    table = digital.reference_samples(samples)  # (n, 5, samples)
    np.testing.assert_array_equal(runs[0].reference, np.moveaxis(table, 0, -1))
    # numpy's vectorised sin, cos and exp (within 4 ulp of libm's) of the same closed form,
    # terms below 10 in size: a few 1e-15 apart; 1e-13 leaves room for other libraries
    for i, reference in enumerate(scenario.references):
        np.testing.assert_allclose(table[i], reference.evaluate(runs[0].t), rtol=1e-13,
                                   atol=1e-13)  # fmt: skip
    digital.reset(runs[0].q[0], runs[0].theta[0])
    with pytest.raises(ParameterError, match=r"reference must have shape \(2, 5, 10\)"):
        digital.kernel_arguments(10, table)
