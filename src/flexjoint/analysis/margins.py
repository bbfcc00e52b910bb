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
    from ..control.arm_base import ArmController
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
    angle = float(scenario.references[0].evaluate(scenario.duration)[0, 0])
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


UNBOUNDED_GAIN = 1e-8
"""A "gain margin" below this is ``1/|L|`` at an open-loop pole on the imaginary axis."""


def margins_of(loop: control.StateSpace, angle: float) -> InputMargins:
    """:class:`InputMargins` of ``loop`` (balanced).

    The gain margin and phase crossover are :func:`control.stability_margins`'. The
    gain crossovers are the imaginary eigenvalues of the Hamiltonian of
    ``|L(jω)| = 1`` (:func:`gain_crossovers`), so that an arm's loop of 30 states
    does not depend on the transfer function's polynomials (python-control's
    ``poly`` method, which loses digits, and may overflow, at that order); the phase
    margin is the crossover of least ``|PM|``, as python-control reports. A phase
    crossing where ``|L| > 1/`` :data:`UNBOUNDED_GAIN` is not a margin: it sits on an
    open-loop pole on the imaginary axis (the undamped spring of a model without
    friction, or ω = 0 for a link without gravity under the estimate's integral
    action), where python-control reports a gain margin of about 1e-14. Of the other
    crossings the one nearest 1 in log scale is kept, as python-control keeps it.
    """
    system = balanced(loop)
    with np.errstate(over="ignore", invalid="ignore"):  # the polynomials; not the margins used
        gms, _, _, w180, _, _ = control.stability_margins(system, returnall=True)
    kept = [(g, w) for g, w in zip(np.atleast_1d(gms), np.atleast_1d(w180), strict=True)
            if g >= UNBOUNDED_GAIN]  # fmt: skip
    gm, wpc = min(kept, key=lambda c: abs(math.log(c[0]))) if kept else (math.inf, math.nan)
    crossings = [(w, _phase_margin(system, w)) for w in gain_crossovers(system)]
    if crossings:
        wgc, pm = min(crossings, key=lambda c: abs(c[1]))
    else:
        wgc, pm = math.nan, math.inf
    delay = math.radians(pm) / wgc if wgc > 0 and math.isfinite(pm) else math.inf
    return InputMargins(float(gm), float(pm), float(delay), float(wgc), float(wpc), angle)


def response(system: control.StateSpace, w: float) -> complex:
    """``L(jω)`` of a SISO ``system`` by one linear solve (no eigen-decomposition)."""
    A, B, C, D = system.A, system.B, system.C, system.D
    x = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B[:, 0])
    return complex(C[0] @ x + D[0, 0])


def _phase_margin(system: control.StateSpace, w: float) -> float:
    """``180° + ∠L(jω)`` with the phase in (−360°, 0°], deg (python-control's rule)."""
    return float(np.remainder(np.degrees(np.angle(response(system, w))), 360.0) - 180.0)


def gain_crossovers(system: control.StateSpace) -> list[float]:
    """Frequencies ω > 0 where ``|L(jω)| = 1``, rad/s, of a SISO ``system`` with D = 0.

    ``jω`` is one exactly when it is an eigenvalue of the Hamiltonian
    ``[[A, B Bᵀ], [−Cᵀ C, −Aᵀ]]`` (the test of the bisection for the H∞ norm);
    candidates within ``1e-3·|λ|`` of the axis (the Hamiltonian of a tracker loop has
    a condition number near 1e14: measured, its axis eigenvalues move off by up to
    4e-6·|λ|, the next ones lie 0.2·|λ| away) are refined by bisection of
    ``|L| − 1`` on ``ω(1 ± 1e-3)`` to the rounding of the solves, and kept only
    where ``|L| − 1`` changes sign there.
    """
    A, B, C = system.A, system.B, system.C
    if np.any(system.D):
        raise ValueError("gain_crossovers takes a loop without feed-through")
    H = np.block([[A, B @ B.T], [-C.T @ C, -A.T]])
    found: list[float] = []
    for lam in np.linalg.eigvals(H):
        w = abs(lam.imag)
        if w <= 0 or abs(lam.real) > 1e-3 * abs(lam):
            continue
        lo, hi = w * (1 - 1e-3), w * (1 + 1e-3)
        f_lo, f_hi = abs(response(system, lo)) - 1, abs(response(system, hi)) - 1
        if f_lo * f_hi > 0:
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f_mid = abs(response(system, mid)) - 1
            if f_mid * f_lo > 0:
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        if not any(abs(lo - v) <= 1e-9 * v for v in found):
            found.append(lo)
    return sorted(found)


def input_margins(scenario: Scenario) -> InputMargins:
    """The margins of :func:`scenario_loop`."""
    return margins_of(*scenario_loop(scenario))


def arm_equilibrium(controller: ArmController, angles: Array) -> tuple[Array, Array]:
    """``([q, θ, q̇, θ̇], x_c)`` of the nominal arm at rest at link angles ``angles`` under
    ``controller``, and the static torques ``τ = K(θ − q)`` there.

    The plant's part is closed form (``θ = q + K⁻¹ g(q)``); the controller's state solves
    ``ẋ_c = 0`` and ``τ_out = τ`` by Gauss–Newton from :func:`operating_point`, as
    :func:`equilibrium` does for one link.
    """
    from ..control.arm_loop_check import operating_point

    arm, n = controller.nominal, controller.n
    r = np.zeros((n, 5))
    r[:, 0] = angles
    plant, xc = operating_point(controller, arm, r)
    q, theta = plant[:n], plant[n : 2 * n]
    tau = arm.stiffness * (theta - q)

    def residual(xc: Array) -> Array:
        w = controller.inputs(q, theta, tau, r, xc)
        moving = controller.A @ xc + controller.B @ w
        return np.concatenate((moving, controller.torque(xc, q, theta, r) - tau))

    for _ in range(8):
        xc = xc - np.linalg.lstsq(_jacobian(residual, xc), residual(xc), rcond=None)[0]
    f = residual(xc)
    scale = max(1.0, float(np.max(np.abs(tau))), float(np.max(np.abs(xc), initial=0.0)))
    if not np.all(np.isfinite(f)) or np.max(np.abs(f)) > 1e-8 * scale:
        raise DesignError(
            f"{controller.name}: no equilibrium at q = {np.round(angles, 6).tolist()} rad "
            f"(residual {np.max(np.abs(f)):.3g}); its margins are not defined there"
        )
    return plant, xc


def arm_open_loop(controller: ArmController, angles: Array) -> control.StateSpace:
    """The arm's loop broken at every motor torque, linearised at rest at ``angles``:
    inputs the applied torques ``τ_in`` (n), outputs the commanded ``τ_out`` (n).

    The controller's linear part enters exactly (``A``, and ``B`` on the torque it
    reads); the plant, the inputs' nonlinear features (gravity, the Kalman law's
    ``a`` and ``j``) and the law are differenced.
    """
    from ..control.arm_base import CHAIN_INPUTS
    from ..model.arm_dynamics import link_accelerations

    arm, n = controller.nominal, controller.n
    plant, xc = arm_equilibrium(controller, angles)
    r = np.zeros((n, 5))
    r[:, 0] = angles
    H, G, Ic = arm.dynamics_coefficients()
    K, inertia = arm.stiffness, arm.rotor_inertia
    tau = K * (plant[n : 2 * n] - plant[:n])
    x0 = np.concatenate((plant, xc))

    def plant_rhs(x: Array) -> Array:
        q, theta, q1 = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
        spring = K * (q - theta)
        q2 = link_accelerations(q, q1, -spring, H, G, Ic, arm.g)
        return np.concatenate((x[2 * n : 4 * n], q2, (spring + tau) / inertia))

    def inputs(x: Array) -> Array:
        return controller.inputs(x[:n], x[n : 2 * n], tau, r, x[4 * n :])

    def torque(x: Array) -> Array:
        return controller.torque(x[4 * n :], x[:n], x[n : 2 * n], r)

    m = controller.state_size
    A = np.zeros((4 * n + m, 4 * n + m))
    A[: 4 * n] = _jacobian(plant_rhs, x0)
    A[4 * n :] = controller.B @ _jacobian(inputs, x0)
    A[4 * n :, 4 * n :] += controller.A
    B = np.zeros((4 * n + m, n))
    B[3 * n : 4 * n] = np.diag(1.0 / inertia)
    B[4 * n :] = controller.B[:, 2 :: CHAIN_INPUTS]  # column τ_i of every joint's inputs
    C = _jacobian(torque, x0)
    return control.ss(A, B, C, np.zeros((n, n)),
                      inputs=[f"tau_in_{i + 1}" for i in range(n)],
                      outputs=[f"tau_out_{i + 1}" for i in range(n)], name="P")  # fmt: skip


def joint_loop(open_loop: control.StateSpace, joint: int) -> control.StateSpace:
    """``L_i(s) = −τ_out,i/τ_in,i`` of :func:`arm_open_loop` broken at joint ``joint``
    (0-based) only, every other joint's loop closed (``τ_in,j = τ_out,j``)."""
    A, B, C = open_loop.A, open_loop.B, open_loop.C
    others = [j for j in range(B.shape[1]) if j != joint]
    closed = A + B[:, others] @ C[others]
    return control.ss(closed, B[:, [joint]], -C[[joint]], 0.0,
                      inputs=[f"tau_in_{joint + 1}"], outputs=[f"minus_tau_out_{joint + 1}"],
                      name=f"L{joint + 1}")  # fmt: skip


def arm_loops(scenario: Scenario) -> tuple[list[control.StateSpace], Array]:
    """Per joint :func:`joint_loop` of ``scenario``'s continuous EID controller on its
    nominal arm at rest at the references' final values, and those angles (rad)."""
    from ..control.arm_eid import arm_eid_controller

    angles = np.array([float(ref.evaluate(scenario.duration)[0, 0])
                       for ref in scenario.references])  # fmt: skip
    plant = arm_open_loop(arm_eid_controller(scenario.arm_design), angles)
    return [joint_loop(plant, i) for i in range(scenario.n)], angles


def joint_margins(scenario: Scenario) -> list[InputMargins]:
    """The margins at the plant input, one per joint (one for a single link): the loop
    broken at that joint's torque, the others closed."""

    if not scenario.is_arm:
        return [input_margins(scenario)]
    loops, angles = arm_loops(scenario)
    return [margins_of(loop, float(a)) for loop, a in zip(loops, angles, strict=True)]
