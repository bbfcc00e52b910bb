"""fl and smc on the derivatives of a Kalman filter instead of the tracker (13).

On coarse encoders the tracker differentiates a quantised angle three times and its
q⁽³⁾ is noise (``docs/estimation.md``); EID with ``estimator = "observer"`` reads
velocities from the steady-state Kalman filter of :mod:`flexjoint.design.kalman`
instead. Here the same filter, with the same intensities, gives fl and smc the
flat chain: from its q̂, θ̂, q̇̂, θ̇̂ and its link disturbance d̂1 and rate ḋ̂1 the
model of :mod:`flexjoint.design.kalman` gives

    q̈̂ = (−K(q̂ − θ̂) − mgL sin q + d̂1)/J,
    q⁽³⁾̂ = (−K(q̇̂ − θ̇̂) − mgL cos q̂ · q̇̂ + ḋ̂1)/J

(q the reading, as in the filter's own model). The tracker's derivatives include
whatever moves the link, d1 too; these do as well. The disturbance is not cancelled
in the torque: that is EID's addition.

The law is :attr:`~flexjoint.control.laws.TorqueLaw.ESTIMATED`: a linear
feedback on the flat error ``e = ξ̂ − ξ_d`` minus a sliding term, then the
converter (15). fl is the LQR gain with no sliding term; smc is the equivalent
control ``−c A e`` with ``k sat(c·e/φ)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...design.kalman import (
    OBSERVER_STATES,
    KalmanWeights,
    ObserverModel,
    filter_part,
    kalman_gain,
)
from ...errors import ScenarioError
from ...model.params import PlantParameters
from ..base import FEATURES, Controller, controller_inputs
from ..eid import converter_constants
from ..laws import TorqueLaw
from ..linear import LinearPart

Array = NDArray[np.float64]
OUTPUTS = ("q_hat", "q_dot_hat", "q_ddot_hat", "q_dddot_linear")
"""The linear part's outputs: the flat chain, q⁽³⁾ without its ``cos q̂ · q̇̂`` term."""


def estimated_controller(
    name: str,
    nominal: PlantParameters,
    kalman: KalmanWeights,
    sample_time: float | None,
    gain: Array,
    sliding: tuple[float, float, Array] = (0.0, 1.0, np.zeros(4)),
) -> Controller:
    """A controller on the Kalman estimate of ``nominal``'s state (module docstring).

    Parameters
    ----------
    name : str
    nominal : PlantParameters
    kalman : KalmanWeights
        Intensities of the filter; its ``sample_time`` or else ``sample_time`` (s) is
        the period of the readings' noise.
    sample_time : float or None
        The loop's sample time, s.
    gain : ndarray, shape (4,)
        ``u_e = gain·e + ...`` on the flat error e, rad/s⁴ per unit.
    sliding : (k, φ, c)
        Switching gain (rad/s⁴), boundary layer (rad/s³) and surface ``s = c·e``.

    Raises
    ------
    ScenarioError
        Without a noise period (a continuous loop and no ``kalman.sample_time``).
    """
    Ts = kalman.sample_time or sample_time
    if Ts is None:
        raise ScenarioError(
            f"{name} on Kalman derivatives needs the period of the readings' noise: "
            "'controller.kalman.sample_time' or a digital loop's 'controller.sample_time'"
        )
    model = ObserverModel.from_nominal(nominal)
    A, B_io = filter_part(model, kalman_gain(model, kalman, Ts))
    inputs = controller_inputs(2, FEATURES[:1])  # q, θ, sin q, τ, reference
    n = len(OBSERVER_STATES)
    B = np.zeros((n, len(inputs)))
    B[:, :4] = B_io
    # states q̂, θ̂, q̇̂, θ̇̂, d̂1, ḋ̂1, d̂2; inputs q, θ, sin q, τ
    K, J = nominal.K, nominal.J
    C = np.zeros((len(OUTPUTS), n))
    C[0, 0] = C[1, 2] = 1.0
    C[2, 0], C[2, 1], C[2, 4] = -K / J, K / J, 1.0 / J
    C[3, 2], C[3, 3], C[3, 5] = -K / J, K / J, 1.0 / J
    D = np.zeros((len(OUTPUTS), len(inputs)))
    D[2, 2] = -nominal.mgL / J
    k, phi, c = sliding
    extra = [nominal.mgL / nominal.J, nominal.K / nominal.J, k, phi]
    params = np.concatenate([converter_constants(nominal), np.ravel(gain), extra, np.ravel(c)])

    def start(q0: float, theta0: float, reference0: Array) -> Array:
        x = np.zeros(n)
        x[0], x[1] = q0, theta0
        return x

    return Controller(
        name=name,
        linear=LinearPart(A, B, C, OBSERVER_STATES, inputs, OUTPUTS, D),
        law=TorqueLaw.ESTIMATED,
        law_params=params,
        start=start,
    )
