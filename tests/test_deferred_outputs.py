"""A continuous run's torque, controller states and δ̃, computed when first read.

The reference is the engine's own eager path, written out here from its two public
pieces (the output product over every state and linear output, then the torque
loop), so these tests check that deferring changes when, not what.
"""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

import flexjoint
from flexjoint.model.disturbance import Disturbances, Velocity, Viscous
from flexjoint.sim import continuous
from flexjoint.sim.deferred import Deferred, DeferredSeries, settle
from flexjoint.sim.result import SimulationResult

DERIVED = ("tau", "controller_states", "delta_tilde")


def _short(name: str = "paper-position") -> flexjoint.Scenario:
    return dataclasses.replace(flexjoint.load_scenario(name), duration=2.0)


def _stored(result: SimulationResult) -> dict[str, object]:
    return {name: result.__dict__[f"_{name}_value"] for name in DERIVED}


@pytest.mark.parametrize("first", DERIVED)
def test_any_first_read_computes_all_three_once(first: str, monkeypatch) -> None:
    calls: list[int] = []
    product = continuous.continuous_outputs

    def counting(steps_data, start, dense, up, down, out):  # type: ignore[no-untyped-def]
        calls.append(start.size)
        return product(steps_data, start, dense, up, down, out)

    monkeypatch.setattr(continuous, "continuous_outputs", counting)
    run = flexjoint.simulate(_short())
    assert calls == [4]  # the plant's four states only, before anything is read
    assert all(isinstance(value, Deferred) for value in _stored(run).values())
    getattr(run, first)
    assert len(calls) == 2 and calls[1] > 4  # one product of every state and output
    for name in DERIVED:  # the other two read what that product gave
        assert getattr(run, name) is getattr(run, name)  # kept, not computed again
    assert len(calls) == 2


def test_read_order_does_not_change_the_values() -> None:
    scenario = _short("paper-tracking")
    forward, backward = flexjoint.simulate(scenario), flexjoint.simulate(scenario)
    a = {name: getattr(forward, name) for name in DERIVED}
    b = {name: getattr(backward, name) for name in reversed(DERIVED)}
    for name in DERIVED:
        np.testing.assert_array_equal(a[name], b[name])
    assert a["tau"].shape == forward.q.shape
    assert a["controller_states"].shape == (forward.q.size, len(forward.controller_labels))


def test_pickle_and_replace_carry_the_values() -> None:
    run = flexjoint.simulate(_short())
    copy = pickle.loads(pickle.dumps(run))
    moved = dataclasses.replace(flexjoint.simulate(_short()), name="moved")
    for name in DERIVED:
        np.testing.assert_array_equal(getattr(copy, name), getattr(run, name))
        np.testing.assert_array_equal(getattr(moved, name), getattr(run, name))
    assert moved.name == "moved"


def test_a_diverged_run_defers_the_samples_it_kept() -> None:
    """A link 'damper' pumping 50 N·m·s/rad in (test_simulation's unstable loop) stops
    the run early; the deferred series stop with the angles, finite."""
    pump = Disturbances(link=Viscous(coefficient=50.0, velocity=Velocity.LINK))
    unstable = dataclasses.replace(_short(), disturbances=pump, duration=5.0)
    run = flexjoint.simulate(unstable)
    assert run.status is flexjoint.Status.DIVERGED
    assert 1 < run.q.size < 5001
    assert run.tau.shape == run.q.shape == run.delta_tilde.shape
    assert run.controller_states.shape[0] == run.q.size
    assert np.all(np.isfinite(run.tau)) and np.all(np.isfinite(run.controller_states))


def test_the_field_stays_required_and_frozen() -> None:
    fields = {f.name: f for f in dataclasses.fields(SimulationResult)}
    for name in DERIVED:
        assert fields[name].default is dataclasses.MISSING
    assert isinstance(SimulationResult.__dict__["tau"], DeferredSeries)
    run = flexjoint.simulate(_short())
    with pytest.raises(dataclasses.FrozenInstanceError):
        run.tau = np.zeros(1)  # type: ignore[misc]
    assert set(settle(run)) >= {f"_{name}_value" for name in DERIVED}
