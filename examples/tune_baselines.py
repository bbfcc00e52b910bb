"""How the baselines' default gains were chosen (same procedure for every baseline).

Each baseline gets a grid over its (at most two) main parameters, run on
both paper presets, each on its perturbed plant (with the disturbances) and
on the nominal one: the very runs ``flexjoint compare`` shows. EID keeps the
paper's weights, so this favours the baselines. The cost is the sum over the
four runs of IAE(q − q_d) divided by the paper EID's IAE on that preset; a
candidate is admissible if all four runs complete with peak |τ| within the
budget (50 N·m position, 100 N·m tracking: about the paper design's 24 and
74 N·m with a margin), at most 5 % overshoot on the set-point, and the
nominal set-point locally stable (closed-loop eigenvalues at the final
state, :func:`flexjoint.analysis.linearize.final_state_poles`).

Run: ``python examples/tune_baselines.py`` (a few minutes); it prints the
best point of each grid, which is what the ``*Settings`` defaults hold.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

import flexjoint
from flexjoint.analysis.compare import PLANTS, nominal_plant, run_one
from flexjoint.analysis.linearize import final_state_poles
from flexjoint.control.baselines import (
    ESOSettings,
    FLMeasurement,
    FLSettings,
    PDSettings,
    SMCSettings,
)
from flexjoint.design.eid import EIDSettings
from flexjoint.design.gains import FeedbackWeights, ObserverWeights
from flexjoint.sim.assembly import controller_of

TORQUE_LIMITS = {"paper-position": 50.0, "paper-tracking": 100.0}  # N·m
OVERSHOOT_LIMIT = 5.0  # %, set-points only (NaN otherwise, which passes)
EID_IAE = {"paper-position": 4.122, "paper-tracking": 1.443}
"""IAE of the paper's EID design on each perturbed preset (``flexjoint simulate``):
the scale that makes the two presets count alike."""

PAPER = flexjoint.load_scenario("paper-position").controller
assert isinstance(PAPER, EIDSettings)

GRIDS = {
    # EID itself, for reference only: its default stays the paper's (50)
    "eid": (
        lambda a, b: dataclasses.replace(
            PAPER, feedback=FeedbackWeights(q2=a), observer=ObserverWeights(rho=b)
        ),
        np.geomspace(10.0, 1e5, 9),
        [1e5, 3e5, 1e6, 3e6, 1e7],
    ),
    "pd": (
        lambda a, b: PDSettings(kp=a, kd=b),
        np.geomspace(1.0, 200.0, 10),
        np.geomspace(0.5, 200.0, 10),
    ),
    "fl": (
        lambda a, b: FLSettings(feedback=FeedbackWeights(q2=a), gamma=300.0),
        np.geomspace(10.0, 1e8, 15),
        [1.0],
    ),
    "fl-oracle": (
        lambda a, b: FLSettings(feedback=FeedbackWeights(q2=a), measurement=FLMeasurement.ORACLE),
        np.geomspace(10.0, 1e8, 15),
        [1.0],
    ),
    "eso": (
        lambda a, b: ESOSettings(controller_bandwidth=a, observer_bandwidth=b),
        [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0],
        [10.0, 20.0, 40.0, 80.0, 120.0, 200.0, 300.0],  # up to γ: the EID tracker's bandwidth
    ),
    "smc": (
        lambda a, b: SMCSettings(surface_pole=a, switching_gain=b, boundary_layer=1.0),
        [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0],
        [5.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0],
    ),
}


def score(settings: object, name: str) -> tuple[float, str] | None:
    """Cost of ``settings`` over both presets and both plants, None if inadmissible."""
    total, notes = 0.0, []
    for preset, limit in TORQUE_LIMITS.items():
        scenario = flexjoint.load_scenario(preset)
        for plant in PLANTS:
            target = scenario if plant == "perturbed" else nominal_plant(scenario)
            run = run_one(dataclasses.replace(target, controller=settings), name)
            m = run.metrics()
            if not run.ok or m.peak_torque > limit or m.overshoot > OVERSHOOT_LIMIT:
                return None
            if preset == "paper-position" and plant == "nominal":
                variant = dataclasses.replace(target, controller=settings)
                poles = final_state_poles(run, variant.true_plant, controller_of(variant))
                if poles.real.max() >= 0.0:  # a limit cycle, not a set-point
                    return None
            total += m.iae / EID_IAE[preset]
            notes.append(f"{m.iae:.3f}")
    return total, "IAE " + "/".join(notes)


def main() -> None:
    for name, (make, first, second) in GRIDS.items():
        best: tuple[float, str] = (np.inf, "none admissible")
        for a, b in itertools.product(first, second):
            settings = make(float(a), float(b))
            scored = score(settings, name)
            if scored is not None and scored[0] < best[0]:
                best = (scored[0], f"{settings}\n           cost {scored[0]:.3f}, {scored[1]}")
        print(f"{name:10s} {best[1]}")


if __name__ == "__main__":
    main()
