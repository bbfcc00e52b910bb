"""The tables the engines keep between runs: what they are keyed on, that they are
read-only, and that they never outgrow their budget."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexjoint
from flexjoint.model.disturbance import Disturbances, Sinusoid, Sum, Term
from flexjoint.reference import Reference
from flexjoint.sim import common


def test_runs_differing_only_in_disturbances_equal_runs_with_an_empty_cache(
    position: flexjoint.Scenario,
) -> None:
    """A second scenario with other disturbances on the same grid must not read the
    first one's table: each run equals the same run with the cache emptied first."""
    short = dataclasses.replace(position, duration=2.0)
    other = dataclasses.replace(
        short, disturbances=Disturbances(link=Sum((Sinusoid(2.0, 3.0),)), motor=Sum())
    )
    cached = [flexjoint.simulate(s).q for s in (short, other, short)]
    fresh = []
    for s in (short, other):
        common._TABLES.clear()
        fresh.append(flexjoint.simulate(s).q)
    np.testing.assert_array_equal(cached[0], fresh[0])
    np.testing.assert_array_equal(cached[1], fresh[1])
    np.testing.assert_array_equal(cached[2], fresh[0])
    assert np.max(np.abs(fresh[0] - fresh[1])) > 1e-3  # the disturbances do matter


class _Ramp(Term):
    """A user-defined term whose slope may change between runs."""

    def __init__(self, slope: float) -> None:
        self.slope = slope

    def time_signal(self, t: np.ndarray) -> np.ndarray:
        return self.slope * t


def test_a_user_defined_term_is_tabulated_every_run() -> None:
    ramp = _Ramp(1.0)
    disturbances = Disturbances(link=Sum((ramp,)), motor=Sum())
    assert not disturbances.built_in
    times = np.linspace(0.0, 1.0, 5)
    first = common.disturbance_table(disturbances, ("test", 5), times)
    ramp.slope = 2.0
    second = common.disturbance_table(disturbances, ("test", 5), times)
    np.testing.assert_array_equal(second[0], 2.0 * times)
    assert not np.array_equal(first, second)


def test_cached_tables_are_read_only_and_within_their_budget(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(common, "TABLE_CACHE_BYTES", 3 * 800)
    monkeypatch.setattr(common, "_TABLES", common.OrderedDict())
    tables = [
        common.cached_table(("test", k), lambda k=k: np.full(100, float(k))) for k in range(5)
    ]
    assert all(not table.flags.writeable for table in tables)
    assert sum(table.nbytes for table in common._TABLES.values()) <= 3 * 800
    assert list(common._TABLES) == [("test", 2), ("test", 3), ("test", 4)]  # the newest kept
    made = []
    again = common.cached_table(("test", 4), lambda: made.append(1) or np.zeros(100))
    assert again is tables[4] and not made
    with pytest.raises(ValueError):
        tables[4][0] = 1.0


class _Shifted(Reference):
    """A user-defined reference whose offset may change between runs."""

    def __init__(self, offset: float) -> None:
        self.offset = offset

    def evaluate(self, t):  # type: ignore[no-untyped-def]
        out = np.zeros((5, np.size(t)))
        out[0] = self.offset
        return out


def test_the_start_of_a_frozen_reference_is_kept_and_any_other_is_evaluated() -> None:
    reference = flexjoint.load_scenario("paper-tracking").reference
    start = common.reference_start(reference)
    np.testing.assert_array_equal(start, reference.evaluate(0.0)[:, 0])
    assert common.reference_start(dataclasses.replace(reference)) is start  # equal values
    assert not start.flags.writeable
    own = _Shifted(0.5)
    assert common.reference_start(own)[0] == 0.5
    own.offset = 1.5
    assert common.reference_start(own)[0] == 1.5


def test_a_user_defined_reference_changed_between_runs_is_followed(
    position: flexjoint.Scenario,
) -> None:
    """Its table was kept by identity, so a second run read the old set point (its final q
    0.945 rad where the new set point 0.5 rad gives 0.473)."""
    own = _Shifted(1.0)
    scenario = dataclasses.replace(position, reference=own, duration=5.0)
    first = flexjoint.simulate(scenario).q
    own.offset = 0.5
    second = flexjoint.simulate(scenario).q
    fresh = flexjoint.simulate(dataclasses.replace(scenario, reference=_Shifted(0.5))).q
    np.testing.assert_array_equal(second, fresh)
    assert abs(first[-1] - second[-1]) > 0.4


def test_reference_tables_share_the_tables_budget(
    position: flexjoint.Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The reference's and its drive's tables are kept within TABLE_CACHE_BYTES with the
    grids' (a fine output grid had kept hundreds of MB per controller), and a run that
    read them equals one that tabulated them afresh."""
    short = dataclasses.replace(position, duration=2.0)
    monkeypatch.setattr(common, "_TABLES", common.OrderedDict())
    cold = flexjoint.simulate(short).q
    kinds = {key[0] for key in common._TABLES}
    assert {"reference", "zero signals", "drive"} <= kinds
    np.testing.assert_array_equal(flexjoint.simulate(short).q, cold)
    monkeypatch.setattr(common, "TABLE_CACHE_BYTES", 50_000)  # the 2001-row tables: no
    monkeypatch.setattr(common, "_TABLES", common.OrderedDict())
    np.testing.assert_array_equal(flexjoint.simulate(short).q, cold)
    assert sum(table.nbytes for table in common._TABLES.values()) <= 50_000


def test_user_defined_signals_compile_no_second_kernel(position: flexjoint.Scenario) -> None:
    """Their tables are tabulated each run, and read-only like the kept ones: writeable,
    they had compiled the kernel and its output loop again (about 10 s, once each)."""
    from flexjoint.sim import kernel
    from flexjoint.sim.assembly import scenario_controller

    short = dataclasses.replace(position, duration=2.0)
    flexjoint.simulate(short)
    controller, _ = scenario_controller(short)
    assert controller is not None
    law = int(controller.law)
    compiled = (len(kernel.KERNELS[law].signatures), len(kernel.output_torques.signatures))
    own_disturbances = Disturbances(link=Sum((_Ramp(0.01),)), motor=Sum())
    for variant in (
        dataclasses.replace(short, reference=_Shifted(1.0)),
        dataclasses.replace(short, disturbances=own_disturbances),
    ):
        assert flexjoint.simulate(variant).ok
    assert (len(kernel.KERNELS[law].signatures), len(kernel.output_torques.signatures)) == compiled
