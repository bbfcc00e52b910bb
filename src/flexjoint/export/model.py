"""What a digital controller is, as plain numbers: the data the C export writes.

Everything :meth:`~flexjoint.control.digital.DigitalController.step` uses,
read from one built controller: the discrete update, the torque law and its
constants, the limiter, the reference generator and the start. Nothing here
is recomputed, so the exported controller is the Python one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..control.digital import DigitalController
from ..control.reference_form import ReferenceModel, reference_model
from ..errors import ParameterError
from ..model.params import PlantParameters

Array = NDArray[np.float64]
OUTPUTS = 4
"""The torque laws read four linear outputs (fewer are zero rows)."""


@dataclass(frozen=True, eq=False)
class ControllerModel:
    """The update of :func:`~flexjoint.control.digital_step.digital_step` as data."""

    name: str
    sample_time: float
    method: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    n_meas: int
    n_features: int
    Phi: Array
    Gamma_y: Array
    gamma_tau: Array
    gamma_deficit: Array
    Gamma_r: Array
    C: Array
    D_y: Array
    D_r: Array
    feedforward: Array | None
    nominal: PlantParameters
    law: int
    law_params: Array
    torque_limit: float
    rate_step: float
    measurement_bound: float
    delay: bool
    frozen: tuple[int, int]
    start_map: Array
    start_inverse: Array
    start_shift: Array
    reference: ReferenceModel

    @property
    def n(self) -> int:
        """Controller states."""
        return self.Phi.shape[0]

    @property
    def m(self) -> int:
        """Measured inputs of the update (angles, then ``sin q``)."""
        return self.Gamma_y.shape[1]


def controller_model(ctrl: DigitalController) -> ControllerModel:
    """The numbers of ``ctrl`` (a built digital controller).

    Raises
    ------
    ParameterError
        If the controller's start is not affine in (q0, θ0, r0) or its
        reference has no closed form here.
    """
    c, d = ctrl.controller, ctrl.discrete
    n, m = c.state_size, c.n_inputs
    block = ctrl.block
    p = min(len(c.linear.outputs), OUTPUTS)

    def rows(matrix: Array) -> Array:
        out = np.zeros((OUTPUTS, matrix.shape[1]))
        out[:p] = matrix[:p]
        return out

    feedforward = None
    nominal = PlantParameters(1.0, 1.0, 1.0, 1.0, 1.0)  # unused without a feed-forward
    if c.feedforward is not None:
        feedforward = rows(np.asarray(c.feedforward.coefficients, dtype=float))
        nominal = c.feedforward.nominal
    limits = ctrl.limits
    labels = c.linear.inputs
    return ControllerModel(
        name=c.name,
        sample_time=ctrl.sample_time,
        method=ctrl.method.value,
        states=c.linear.states,
        inputs=(*labels[:m], *labels[m + 1 :]),
        outputs=tuple(c.linear.outputs[:p]),
        n_meas=c.n_meas,
        n_features=c.n_features,
        Phi=block[:n, :n],
        Gamma_y=block[:n, n : n + m],
        gamma_tau=block[:n, n + m],
        gamma_deficit=block[:n, n + m + 1],
        Gamma_r=np.ascontiguousarray(d.Gamma_s[:, m:]),
        C=block[n : n + OUTPUTS, :n],
        D_y=block[n : n + OUTPUTS, n : n + m],
        D_r=rows(d.D_d[:, m:]),
        feedforward=feedforward,
        nominal=nominal,
        law=int(c.law),
        law_params=np.asarray(c.law_params, dtype=float),
        torque_limit=float(limits[0]),
        rate_step=float(limits[1]),
        measurement_bound=float(limits[2]),
        delay=bool(limits[3] > 0.0),
        frozen=(int(limits[4]), int(limits[5])),
        start_map=_affine_start(ctrl),
        start_inverse=np.asarray(np.linalg.inv(d.M), dtype=float),
        start_shift=np.asarray(d.S, dtype=float),
        reference=reference_model(ctrl.reference),
    )


def _affine_start(ctrl: DigitalController) -> Array:
    """``E`` with ``x(0) = E [q0, θ0, r0 (5), 1]``, probed from the controller's start."""
    c = ctrl.controller
    zero = np.zeros(5)
    base = c.initial_state(0.0, 0.0, zero)
    columns = []
    for i in range(7):
        unit = np.zeros(7)
        unit[i] = 1.0
        columns.append(c.initial_state(unit[0], unit[1], unit[2:]) - base)
    E = np.column_stack([*columns, base]) if c.state_size else np.zeros((0, 8))
    rng = np.random.default_rng(0)
    probe = rng.standard_normal(7)
    expected = c.initial_state(probe[0], probe[1], probe[2:])
    if not np.allclose(E @ np.append(probe, 1.0), expected, rtol=1e-12, atol=1e-12):
        raise ParameterError(
            f"controller {c.name!r} starts from a non-affine map of the first readings; "
            "the C export writes affine starts only"
        )
    return E
