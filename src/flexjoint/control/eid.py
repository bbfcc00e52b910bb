"""The EID controller: tracker (13), observer (19), estimator (32), filter (33),
feedback (41) and control law (35) as one linear part, plus the converter (15).

The controller sees only the measured angles q, θ and the reference: its
interface has no argument through which a velocity could reach it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ..design.eid import EIDDesign, ObserverStart, TrackerStart
from .converter import converter_torque
from .linear import LinearPart
from .tracker import tracker_matrices

LINEAR_INPUTS = ("q", "q_ref", "q_ref_d1", "q_ref_d2", "q_ref_d3")
LINEAR_OUTPUTS = ("u_e", "z2", "z3", "delta_tilde")


@dataclass(frozen=True, eq=False)
class EIDController:
    """Position-only EID controller built from a design.

    Parameters
    ----------
    design : EIDDesign
        Gains and settings; the converter uses ``design.nominal``.
    """

    design: EIDDesign
    linear: LinearPart = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "linear", _build_linear_part(self.design))

    @property
    def state_size(self) -> int:
        """Number of controller states (4 tracker + 4 observer + filter order)."""
        return len(self.linear.states)

    @cached_property
    def fastest_mode(self) -> float:
        """Largest eigenvalue modulus of the linear part, rad/s (sets the RK4 step)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.linear.A))))

    @cached_property
    def block_transposed(self) -> NDArray[np.float64]:
        """The linear part as the compiled kernel takes it."""
        return self.linear.block_transposed()

    @cached_property
    def converter_constants(self) -> NDArray[np.float64]:
        """``[IJ/K, K, I, mgL/J]`` of the nominal model, for (15)."""
        p = self.design.nominal
        return np.array([p.I * p.J / p.K, p.K, p.I, p.mgL / p.J])

    def initial_state(self, q0: float, reference0: NDArray[np.float64]) -> NDArray[np.float64]:
        """Controller state at t = 0 from the measured ``q(0)`` and ``q_d⁽ᵏ⁾(0)``.

        The tracker starts per :class:`TrackerStart`, the observer per
        :class:`ObserverStart`, the filter at zero (no disturbance estimate).
        """
        settings = self.design.settings
        x = np.zeros(self.state_size)
        z = x[:4]
        if settings.tracker_start is TrackerStart.MEASURED:
            z[0] = q0
        if settings.observer_start is ObserverStart.MEASURED:
            x[4:8] = measured_error(z, q0, reference0)
        return x

    def outputs(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """``[u_e, z2, z3, δ̃]`` of the linear part (strictly proper: state only)."""
        return np.asarray(self.linear.C @ state)

    def derivative(
        self, state: NDArray[np.float64], q: float, reference: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Time derivative of the controller state, driven by the measured q only."""
        w = np.concatenate(([q], reference[:4]))
        return np.asarray(self.linear.A @ state + self.linear.B @ w)

    def torque(
        self, state: NDArray[np.float64], q: float, theta: float, reference: NDArray[np.float64]
    ) -> float:
        """Motor torque τ of the converter (15), N·m."""
        u_e, z2, z3, _ = self.outputs(state)
        c = self.converter_constants
        return float(
            converter_torque(
                float(u_e),
                q,
                theta,
                float(z2),
                float(z3),
                float(reference[2]),
                float(reference[4]),
                c[0],
                c[1],
                c[2],
                c[3],
            )
        )


def measured_error(
    z: NDArray[np.float64], q: float, reference: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Error ``y = [q − q_d, z2 − q̇_d, z3 − q̈_d, z4 − q_d⁽³⁾]`` seen by the observer.

    e1 is measured directly; e2..e4 are the tracker estimates e_js of (15).
    """
    return np.array(
        [q - reference[0], z[1] - reference[1], z[2] - reference[2], z[3] - reference[3]]
    )


def _build_linear_part(design: EIDDesign) -> LinearPart:
    """Assemble the controller's LTI part; see the module docstring."""
    A, B, C = design.system.A, design.system.B, design.system.C
    Kl, Kf = design.Kl, design.Kf
    Bp = design.system.B_pinv
    Az, bz = tracker_matrices(design.settings.gamma)
    Af, Bf, Cf = design.settings.lowpass.estimator_realization()
    nf = Af.shape[0]

    # y = Ey_z z + Ey_w w with w = [q, q_d, q̇_d, q̈_d, q_d⁽³⁾]
    Ey_z = np.diag([0.0, 1.0, 1.0, 1.0])
    Ey_w = np.zeros((4, 5))
    Ey_w[0, 0] = 1.0
    Ey_w[np.arange(4), np.arange(1, 5)] = -1.0
    # v = B⁺K_l(y − Cê) drives F/(1 − F); δ̃ = Cf x_f.
    v_y = Bp @ Kl

    n = 8 + nf
    Ac = np.zeros((n, n))
    Bc = np.zeros((n, 5))
    Ac[:4, :4] = Az
    Bc[:4, 0] = bz
    Ac[4:8, :4] = Kl @ Ey_z
    Ac[4:8, 4:8] = A + B @ Kf - Kl @ C
    Bc[4:8] = Kl @ Ey_w
    Ac[8:, :4] = Bf @ v_y @ Ey_z
    Ac[8:, 4:8] = -Bf @ v_y @ C
    Ac[8:, 8:] = Af
    Bc[8:] = Bf @ v_y @ Ey_w

    Cc = np.zeros((4, n))
    Cc[0, 4:8] = Kf[0]
    Cc[0, 8:] = -Cf[0]
    Cc[1, 1] = 1.0
    Cc[2, 2] = 1.0
    Cc[3, 8:] = Cf[0]
    states = (
        "z1",
        "z2",
        "z3",
        "z4",
        "e_hat1",
        "e_hat2",
        "e_hat3",
        "e_hat4",
        *(f"filter{k + 1}" for k in range(nf)),
    )
    return LinearPart(Ac, Bc, Cc, states, LINEAR_INPUTS, LINEAR_OUTPUTS)
