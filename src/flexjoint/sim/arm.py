"""Continuous-time simulation of an n-link arm under its EID controller.

The engine takes parts (true arm, controller, per-joint references,
disturbances and initial states), never a scenario; RK4 on the whole loop in
:mod:`flexjoint.sim.arm_kernel`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..control.arm_eid import ArmController
from ..errors import ParameterError
from ..model.arm import ArmParameters
from ..model.disturbance import Disturbances
from ..model.plant import InitialState
from ..reference import Reference
from .arm_kernel import integrate_arm
from .common import divergence_message
from .integrator import STATUS_OK
from .result import Status

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from ..analysis.metrics import Metrics

Array = NDArray[np.float64]
STABILITY_MARGIN = 1.0
"""Automatic step: ``h·|λ|max ≤ 1`` on the controller's fastest mode (RK4 is
stable to 2.8); measured on the two-link presets it keeps q within 1e-9 rad of
a step 4× smaller."""


@dataclass(frozen=True, eq=False)
class ArmResult:
    """Time series of one arm run; per-joint signals are columns.

    Attributes
    ----------
    t : ndarray, shape (N,)
        s.
    q, theta, q_dot, theta_dot : ndarray, shape (N, n)
        Link and motor angles (rad) and velocities (rad/s).
    tau : ndarray, shape (N, n)
        Applied motor torques, N·m.
    reference : ndarray, shape (n, 5, N)
        Each joint's q_d and its four derivatives.
    delta_tilde : ndarray, shape (N, n)
        Each chain's filtered EID estimate δ̃ (33), rad/s⁴.
    controller_states : ndarray, shape (N, n_c)
    status : Status
    message : str
    name : str
    """

    t: Array
    q: Array
    theta: Array
    q_dot: Array
    theta_dot: Array
    tau: Array
    reference: Array = field(repr=False)
    delta_tilde: Array = field(repr=False)
    controller_states: Array = field(repr=False)
    status: Status = Status.OK
    message: str = ""
    name: str = ""

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def ok(self) -> bool:
        """True when the run completed."""
        return self.status is Status.OK

    @property
    def error(self) -> Array:
        """Tracking errors ``q − q_d``, rad, shape (N, n)."""
        return np.asarray(self.q - self.reference[:, 0, :].T)

    def metrics(self, after: float = 5.0, band: float = 0.02) -> tuple[Metrics, ...]:
        """Per-joint :class:`~flexjoint.analysis.metrics.Metrics` (settling, errors, torque)."""
        from ..analysis.metrics import metrics_from_series

        return tuple(
            metrics_from_series(self.t, self.q[:, i], self.theta[:, i], self.tau[:, i],
                                self.reference[i, 0], after=after, band=band)
            for i in range(self.n)
        )

    def to_pandas(self) -> pd.DataFrame:
        """One column per signal and joint (``q1``, ``q2``, …), indexed by t."""
        import pandas as pd

        columns: dict[str, Array] = {}
        for name in ("q", "theta", "q_dot", "theta_dot", "tau", "delta_tilde"):
            for i in range(self.n):
                columns[f"{name}{i + 1}"] = getattr(self, name)[:, i]
        for i in range(self.n):
            columns[f"q_ref{i + 1}"] = self.reference[i, 0]
        return pd.DataFrame(columns, index=pd.Index(self.t, name="t"))

    def plot(self, title: str | None = None) -> Figure:
        """Angles, errors and torques per joint (:mod:`flexjoint.report.arm_figures`)."""
        from ..report.arm_figures import plot_arm_result

        return plot_arm_result(self, title=title)


def simulate_arm(
    true_arm: ArmParameters,
    controller: ArmController,
    references: Sequence[Reference],
    disturbances: Sequence[Disturbances],
    initial: Sequence[InitialState],
    duration: float,
    output_step: float = 1e-3,
    step: float | None = None,
    torque_limit: float = math.inf,
    bound: float = 1e6,
    name: str = "",
) -> ArmResult:
    """Simulate the arm's closed loop, RK4 with a fixed step.

    Parameters
    ----------
    true_arm : ArmParameters
        The plant integrated (perturbed parameters).
    controller : ArmController
        Designed on the nominal arm.
    references, disturbances, initial : sequence
        One per joint: q_d,i (with four derivatives), (ε1,i, ε2,i), and the
        joint's initial state.
    duration, output_step : float
        s (> 0); outputs at ``0, output_step, …``.
    step : float, optional
        Integration step, s; default ``output_step / ⌈output_step·|λ|max⌉``.
    torque_limit : float
        Per-joint actuator limit, N·m (> 0; inf for none).
    bound : float
        A run stops as diverged when an angle or velocity exceeds this.
    """
    n = true_arm.n
    if controller.n != n:
        raise ParameterError(
            f"the controller is designed for {controller.n} joints, the arm has {n}"
        )
    for what, items in (("references", references), ("disturbances", disturbances),
                        ("initial", initial)):
        if len(items) != n:
            raise ParameterError(f"{what} must hold one entry per joint ({n}), got {len(items)}")
    duration = positive("duration", duration)
    output_step = positive("output_step", output_step)
    if output_step > duration:
        raise ParameterError(
            f"output_step must be <= duration ({duration:g} s), got {output_step!r}"
        )
    torque_limit = positive("torque_limit", torque_limit) if math.isfinite(torque_limit) \
        else math.inf
    every = _substeps(controller, output_step, step)
    h = output_step / every
    steps = round(duration / output_step) * every
    half_times: Array = 0.5 * h * np.arange(2 * steps + 1, dtype=np.float64)
    ref = np.stack([r.evaluate(half_times) for r in references])
    eps = [d.time_signals(half_times) for d in disturbances]
    eps1 = np.ascontiguousarray(np.stack([e[0] for e in eps]))
    eps2 = np.ascontiguousarray(np.stack([e[1] for e in eps]))
    gains = np.array([d.velocity_matrix().ravel() for d in disturbances])
    plant0 = np.array([s.as_array() for s in initial])  # (n, 4): q, θ, q̇, θ̇
    xc0 = controller.initial_state(plant0[:, 0], plant0[:, 1], ref[:, :, 0])
    x0 = np.concatenate([plant0[:, 0], plant0[:, 1], plant0[:, 2], plant0[:, 3], xc0])
    ctrl = (controller.A, controller.B, controller.C, controller.D, controller.chain_states)
    H, G, Ic = true_arm.dynamics_coefficients()
    plant = (H, G, Ic, true_arm.g, true_arm.stiffness, true_arm.rotor_inertia)
    states, torques, status, failed = integrate_arm(
        x0, h, steps, every, ctrl, controller.converter_constants(), plant,
        eps1, eps2, gains, ref, torque_limit, bound,
    )
    rows = states.shape[0]
    xc = states[:, 4 * n :]
    outputs = xc @ controller.C.T  # the D part of δ̃ is zero: it is a filter state
    return ArmResult(
        t=np.arange(rows) * output_step,
        q=states[:, :n],
        theta=states[:, n : 2 * n],
        q_dot=states[:, 2 * n : 3 * n],
        theta_dot=states[:, 3 * n : 4 * n],
        tau=torques,
        reference=np.ascontiguousarray(ref[:, :, : 2 * (rows - 1) * every + 1 : 2 * every]),
        delta_tilde=np.ascontiguousarray(outputs[:, 3::4]),
        controller_states=xc,
        status=Status.OK if status == STATUS_OK else Status.DIVERGED,
        message="" if status == STATUS_OK else divergence_message(status, failed * h, bound),
        name=name,
    )


def _substeps(controller: ArmController, output_step: float, step: float | None) -> int:
    if step is not None:
        step = positive("solver.step", step)
        return max(1, math.ceil(output_step / step - 1e-9))
    fastest = float(np.max(np.abs(np.linalg.eigvals(controller.A))))
    return max(1, math.ceil(output_step * fastest / STABILITY_MARGIN - 1e-9))
