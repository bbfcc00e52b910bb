"""Stability margins of the loop broken at the plant input τ (the actuator).

The closed loop of the nominal plant (4)-(5) and the scenario's continuous
controller is linearised at its equilibrium at the set-point (or, for a moving
reference, at its final value held). Broken at τ, the torque the plant receives
drives the plant and the controller's own model input (a Kalman estimator reads
the applied torque), and the loop returns the torque the controller commands:
``L(s) = −τ_out/τ_in``, negative feedback. Its gain, phase and delay margins
come from :func:`control.stability_margins` on a balanced realization.

A digital loop is approximated by its continuous controller here; the sampled
loop with its delay is what the certificate's spectral radius checks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..design.observer_eid import linearized_plant
from ..errors import DesignError

if TYPE_CHECKING:
    from ..control.base import Controller
    from ..model.params import PlantParameters
    from ..scenario import Scenario

Array = NDArray[np.float64]
RELATIVE_STEP = 1e-6
"""Central differences at ``1e-6 · max(1, |x|)``: truncation O(1e-12) relative."""


@dataclass(frozen=True)
class InputMargins:
    """Margins of ``L(s)`` at the plant input.

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may change before instability, 1
        (python-control's ``gm``: below 1 it is a lower limit, as for a plant that
        is not open-loop stable; ``inf`` if none).
    phase_margin : float
        deg.
    delay_margin : float
        Phase margin over the gain crossover, s: the pure delay the loop tolerates.
    gain_crossover, phase_crossover : float
        Frequencies where ``|L| = 1`` and where the phase crosses −180°, rad/s.
    angle : float
        The link angle of the equilibrium, rad.
    """

    gain_margin: float
    phase_margin: float
    delay_margin: float
    gain_crossover: float
    phase_crossover: float
    angle: float

    def as_dict(self) -> dict[str, float | None]:
        """JSON-ready mapping; NaN and inf become ``None``."""
        return {k: (v if math.isfinite(v) else None) for k, v in asdict(self).items()}


def _command(x: Array, controller: Controller, r: Array) -> float:
    return controller.torque(x[4:], x[:4], r)


def equilibrium(plant: PlantParameters, controller: Controller, angle: float) -> Array:
    """``[q, θ, q̇, θ̇, x_c]`` at rest at ``q = angle`` under ``controller``.

    The plant's part is closed form (``θ = q + mgL sin q / K``, ``τ = mgL sin q``);
    the controller's state solves ``ẋ_c = 0`` and ``τ_out = τ`` by Gauss–Newton
    (minimum-norm steps: an integrator's level is fixed by the torque).
    """
    tau = plant.mgL * math.sin(angle)
    y = np.array([angle, angle + tau / plant.K, 0.0, 0.0])
    r = np.array([angle, 0.0, 0.0, 0.0, 0.0])
    xc = controller.initial_state(y[0], y[1], r)

    def residual(xc: Array) -> Array:
        x = np.concatenate((y, xc))
        moving = controller.derivative(xc, y, tau, r)
        return np.concatenate((moving, [_command(x, controller, r) - tau]))

    for _ in range(8):
        xc = xc - np.linalg.lstsq(_jacobian(residual, xc), residual(xc), rcond=None)[0]
    f = residual(xc)
    scale = max(1.0, abs(tau), float(np.max(np.abs(xc), initial=0.0)))
    if not np.all(np.isfinite(f)) or np.max(np.abs(f)) > 1e-8 * scale:
        raise DesignError(
            f"{controller.name}: no equilibrium at q = {angle:g} rad (residual "
            f"{np.max(np.abs(f)):.3g}); its margins are not defined there"
        )
    return np.concatenate((y, xc))


def _jacobian(fun: Callable[[Array], Array], x: Array) -> Array:
    """Central differences of ``fun`` at ``x`` (:data:`RELATIVE_STEP`)."""
    columns = []
    for i in range(x.size):
        h = RELATIVE_STEP * max(1.0, abs(float(x[i])))
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        columns.append((fun(up) - fun(down)) / (2.0 * h))
    return np.column_stack(columns)


def input_loop(plant: PlantParameters, controller: Controller, angle: float) -> control.StateSpace:
    """``L(s) = −τ_out/τ_in`` of the loop broken at τ, linearised at rest at ``angle``.

    The plant (4)-(5) and the controller's linear part enter exactly (the tracker's
    γ⁴ entries would drown central differences in rounding); only the torque law is
    differenced, in its outputs ``v`` and the angles it reads.
    """
    from ..control.law_kernel import torque_law

    x = equilibrium(plant, controller, angle)
    r = np.array([angle, 0.0, 0.0, 0.0, 0.0])
    A_p, b_p = linearized_plant(plant, angle)
    # the linear part's measured inputs [q, θ][:n_meas], then sin q, against [q, θ, q̇, θ̇]
    rows = [np.eye(4)[0], np.eye(4)[1]][: controller.n_meas]
    rows += [math.cos(angle) * np.eye(4)[0]][: controller.n_features]
    dy = np.array(rows).reshape(len(rows), 4)
    linear, n = controller.linear, controller.state_size
    v0 = controller.outputs(x[4:], x[:4], r)
    p = min(v0.size, 4)

    def law(z: Array) -> Array:  # z = [v0..v3, q, θ]: the law's arguments that move
        v = z[:4]
        tau = torque_law(  # type: ignore[call-arg]  # a numba dispatcher
            int(controller.law), v[0], v[1], v[2], v[3], z[4], z[5], 0.0, 0.0,
            *map(float, r), controller.law_params,
        )  # fmt: skip
        return np.array([tau])

    point = np.concatenate((np.pad(v0[:p], (0, 4 - p)), x[:2]))
    grad = _jacobian(law, point)[0]
    dv_dx = np.zeros((4, 4 + n))
    dv_dx[:p, :4] = linear.D[:p, : controller.n_inputs] @ dy
    dv_dx[:p, 4:] = linear.C[:p]
    C = grad[:4] @ dv_dx
    C[:2] += grad[4:]
    A = np.zeros((4 + n, 4 + n))
    A[:4, :4] = A_p
    A[4:, :4] = controller.B_meas @ dy
    A[4:, 4:] = linear.A
    B = np.concatenate((b_p, controller.b_tau))[:, None]
    return control.ss(A, B, -C[None, :], 0.0, inputs=["tau_in"], outputs=["minus_tau_out"],
                      name="L")  # fmt: skip


def scenario_loop(scenario: Scenario) -> tuple[control.StateSpace, float]:
    """:func:`input_loop` of ``scenario``'s continuous controller on its nominal plant at
    its set-point (a moving reference: its final value, held), and that angle (rad)."""
    from ..sim.assembly import scenario_controller

    controller, refusal = scenario_controller(scenario, True)
    if controller is None:
        raise DesignError(refusal)
    angle = float(scenario.reference.evaluate(scenario.duration)[0, 0])
    return input_loop(scenario.nominal, controller, angle), angle


def balanced(system: control.StateSpace) -> control.StateSpace:
    """``system`` after a diagonal similarity that balances its ``A`` (scipy's
    ``matrix_balance``, no permutation): the same transfer function, but the tracker's
    γ⁴ = 8e9 entries no longer cost python-control's polynomial margins four digits
    (two realizations of one loop agree to 1e-8 balanced, to 5e-4 unbalanced)."""
    A, scale = scipy.linalg.matrix_balance(system.A, permute=False)
    inverse = np.diag(1.0 / np.diag(scale))
    return control.ss(A, inverse @ system.B, system.C @ scale, system.D,
                      inputs=system.input_labels, outputs=system.output_labels)  # fmt: skip


def margins_of(loop: control.StateSpace, angle: float) -> InputMargins:
    """:class:`InputMargins` of ``loop`` by :func:`control.stability_margins` (balanced)."""
    gm, pm, _, wpc, wgc, _ = control.stability_margins(balanced(loop))
    delay = math.radians(pm) / wgc if wgc > 0 and math.isfinite(pm) else math.inf
    return InputMargins(float(gm), float(pm), float(delay), float(wgc), float(wpc), angle)


def input_margins(scenario: Scenario) -> InputMargins:
    """The margins of :func:`scenario_loop`."""
    return margins_of(*scenario_loop(scenario))
