"""From an arm scenario to its digital controller, with its sampled loop checked when
it is built.

The check: the one-sample map of the sampled loop on the nominal arm (the
controller's own discrete update and law, the plant integrated over Ts under
the held torque, the torque in flight a state under a one-sample delay) is
linearised by central differences at frozen points of the references (plant
and tracker on the references and their derivatives, observer and filter at
zero); the loop is locally stable there if the map's spectral radius is below
1. As for a single link (:mod:`flexjoint.control.loop_check`), failing at more
than half of the points means the discretisation cannot work at Ts (measured:
zoh at 2 ms on both two-link presets, ρ ≈ 1.02-1.03 at every point).

Without a discretization the builder tries foh, tustin, then zoh: zoh passes
the check at 1 ms (ρ ≤ 1.0007, unstable at one frozen point of the move) but
lags, ending ``two-link-tracking`` 0.10 / 0.07 rad off where foh ends
0.014 / 0.019 rad off, as the continuous loop does.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..control.arm_base import ArmController
from ..control.arm_digital import MEASUREMENT_BOUND, ArmDigitalController
from ..control.arm_eid import arm_eid_controller
from ..control.arm_law_kernel import MATRICES, WORK_ROWS
from ..control.arm_loop_check import (
    FrozenPointVerdict,
    central_jacobian,
    operating_point,
    scan_frozen_points,
)
from ..control.digital import AntiWindup
from ..control.discretize import Discretization
from ..errors import DesignError, ParameterError
from ..model.arm import ArmParameters
from ..scenario import Scenario
from .arm_kernel import plant_held, plant_of, quiet_disturbances
from .arm_sampled import PLANT_RESOLUTION

Array = NDArray[np.float64]
ORDER = (Discretization.FOH, Discretization.TUSTIN, Discretization.ZOH)
"""Discretisations tried, in order, when the caller names none."""


@dataclass(frozen=True)
class ArmLoopVerdict(FrozenPointVerdict):
    """The largest spectral radius found, when, and the share of unstable points."""

    spectral_radius: float
    time: float
    unstable_fraction: float


def check_arm_loop(
    digital: ArmDigitalController, nominal: ArmParameters, duration: float
) -> ArmLoopVerdict:
    """The verdict of the module docstring for ``digital`` on ``nominal``.

    Remembered by value (the controller's matrices and law, its references, sample
    time, discretisation, delay and limit, the arm and the duration): a scenario's
    repeated runs, a study's chunks and a comparison check a loop once (it is
    about 0.5 s of Jacobians on two joints, as long as the run itself)."""
    key = _loop_key(digital, nominal, duration)
    if key not in _VERDICTS:
        worst, when, fraction = scan_frozen_points(
            lambda t: _spectral_radius(digital, nominal, t), duration, 1.0
        )
        _VERDICTS[key] = ArmLoopVerdict(spectral_radius=worst, time=when,
                                        unstable_fraction=fraction)
        while len(_VERDICTS) > VERDICTS_REMEMBERED:
            _VERDICTS.popitem(last=False)
    return _VERDICTS[key]


VERDICTS_REMEMBERED = 64
_VERDICTS: OrderedDict[tuple[object, ...], ArmLoopVerdict] = OrderedDict()


def _loop_key(digital: ArmDigitalController, nominal: ArmParameters,
              duration: float) -> tuple[object, ...]:
    c = digital.controller
    law = c.kernel_parts()
    arrays = (c.A, c.B, c.C, c.D, law.gravity_scale, law.sliding, law.decoupling,
              *(() if c.feedforward is None else (c.feedforward,)))
    return (c.name, int(c.law), c.nominal, tuple(a.tobytes() for a in arrays),
            tuple(a.shape for a in arrays), digital.references, digital.sample_time,
            digital.discrete.method, digital.computation_delay, digital.torque_limit,
            nominal, float(duration))


def _spectral_radius(digital: ArmDigitalController, arm: ArmParameters, t: float) -> float:
    c: ArmController = digital.controller
    n = c.n
    r = np.array([ref.evaluate(t)[:, 0] for ref in digital.references])  # (n, 5)
    plant0, xc = operating_point(c, arm, r)
    d = digital.discrete
    xi0 = d.discrete_state(xc, digital.sampled(plant0[:n], plant0[n : 2 * n], r))
    delay = digital.computation_delay
    X0 = np.concatenate([plant0, xi0, np.zeros(n) if delay else np.zeros(0)])
    Ts = d.sample_time
    m = max(1, math.ceil(Ts * arm.spring_frequency() / PLANT_RESOLUTION))
    plant = plant_of(arm)
    quiet = quiet_disturbances(n, 2 * m + 1)
    work = (np.zeros((5, 4 * n)), np.zeros((WORK_ROWS, n)), np.zeros((MATRICES, n, n)))

    def one_sample(X: Array) -> Array:
        x, xi = X[: 4 * n].copy(), X[4 * n : 4 * n + c.state_size]
        tau, s, f = digital.evaluate(xi, x[:n], x[n : 2 * n], r)
        acting = X[4 * n + c.state_size :] if delay else tau
        plant_held(x, np.ascontiguousarray(acting), 0, m, Ts / m, plant, quiet, work, math.inf)
        xi_next = digital.advance(xi, s, acting, f)
        return np.concatenate([x, xi_next, tau if delay else np.zeros(0)])

    J = central_jacobian(one_sample, X0)
    if not np.all(np.isfinite(J)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(J))))


def arm_digital_controller(
    scenario: Scenario,
    sample_time: float,
    discretization: Discretization | None = None,
    computation_delay: bool | None = None,
    allow_unworkable: bool = False,
    controller: ArmController | None = None,
) -> ArmDigitalController:
    """The EID controller of ``scenario`` (or ``controller``) as a digital loop at
    ``sample_time`` (s).

    Use ``ctrl.reset(q0, theta0)``, then ``tau = ctrl.step(q, theta)`` once per
    sample (one angle per joint). ``discretization`` and ``computation_delay``
    default to the scenario's (``[controller] discretization`` and
    ``computation_delay``); without a discretization the first of foh, tustin and
    zoh (:data:`ORDER`) whose sampled loop works on the nominal arm is used.

    Raises
    ------
    DesignError
        If the EID design is refused (:attr:`Scenario.refusal`) or no
        discretisation tried works at ``sample_time`` (the message gives the spectral
        radii), unless ``allow_unworkable``.
    """
    if controller is None:
        refusal = scenario.refusal
        if refusal is not None and not allow_unworkable:
            raise DesignError(f"refused: {refusal}")
        controller = arm_eid_controller(scenario.arm_design)
    loop = scenario.digital
    if discretization is None and loop is not None:
        discretization = loop.discretization
    if computation_delay is None:
        computation_delay = loop is not None and loop.computation_delay
    methods = (discretization,) if discretization is not None else ORDER
    bound = MEASUREMENT_BOUND if loop is None else loop.measurement_bound
    rule = AntiWindup.NONE if loop is None else loop.anti_windup
    verdicts = []
    for method in methods:
        try:
            digital = ArmDigitalController(controller, scenario.references, sample_time,
                                           method, computation_delay, scenario.torque_limit,
                                           bound, scenario.actuator.rate_limit, rule)
        except ParameterError:
            if discretization is not None:
                raise
            continue  # tustin, for a controller whose estimator reads its own torque
        verdict = check_arm_loop(digital, scenario.arm, scenario.duration)
        if not verdict.unworkable or allow_unworkable:
            return digital
        verdicts.append((method, verdict))
    found = "; ".join(
        f"{m.value}: spectral radius {v.spectral_radius:.4f} at t = {v.time:g} s, unstable at "
        f"{v.unstable_fraction:.0%} of the points" for m, v in verdicts
    )
    raise DesignError(
        f"{scenario.name}, {controller.name}: the sampled loop cannot work at "
        f"controller.sample_time = "
        f"{sample_time:g} s ({found}); use a shorter sample time or another discretization"
    )
