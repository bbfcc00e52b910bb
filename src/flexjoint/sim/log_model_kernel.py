"""Compiled replay of a rig's log: the plant (4)-(5) with friction, driven by the
recorded torque, from the recorded state at the start of each segment.

Per sample the torque is held (as a digital loop holds it) and the plant takes
``substeps`` classical RK4 steps. With ``s(v) = tanh(v / width)`` the smoothed sign:

    J q̈ = −K(q − θ) − mgL sin q − b_link q̇
    I θ̈ =  K(q − θ) + τ + τ_offset − b_motor θ̇ − c_motor s(θ̇)
"""

from __future__ import annotations

import numba
import numpy as np

J_, B_LINK, MGL, K_, I_, B_MOTOR, C_MOTOR, OFFSET = range(8)
"""Positions in the parameter vector, as :data:`flexjoint.analysis.identify.PARAMETERS`."""


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rate(x, tau, p, width, out):  # pragma: no cover - compiled
    spring = p[K_] * (x[0] - x[1])
    out[0] = x[2]
    out[1] = x[3]
    out[2] = (-spring - p[MGL] * np.sin(x[0]) - p[B_LINK] * x[2]) / p[J_]
    friction = p[B_MOTOR] * x[3] + p[C_MOTOR] * np.tanh(x[3] / width)
    out[3] = (spring + tau + p[OFFSET] - friction) / p[I_]


@numba.njit(cache=True, error_model="numpy")
def replay(p, tau, starts, first, length, h, substeps, width, q_out, theta_out):
    # pragma: no cover - compiled
    """Replay segment ``s`` from state ``starts[s]`` at sample ``first[s]`` for ``length``
    samples of ``h`` s, writing the angles at the samples into ``q_out``, ``theta_out``
    (same indexing as ``tau``); returns False if a state stopped being finite."""
    x = np.empty(4)
    y = np.empty(4)
    k1 = np.empty(4)
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    step = h / substeps
    for s in range(starts.shape[0]):
        for i in range(4):
            x[i] = starts[s, i]
        for k in range(first[s], first[s] + length):
            q_out[k] = x[0]
            theta_out[k] = x[1]
            held = tau[k]
            for _ in range(substeps):
                _rate(x, held, p, width, k1)
                for i in range(4):
                    y[i] = x[i] + 0.5 * step * k1[i]
                _rate(y, held, p, width, k2)
                for i in range(4):
                    y[i] = x[i] + 0.5 * step * k2[i]
                _rate(y, held, p, width, k3)
                for i in range(4):
                    y[i] = x[i] + step * k3[i]
                _rate(y, held, p, width, k4)
                for i in range(4):
                    x[i] += step / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
            if not (np.isfinite(x[0]) and np.isfinite(x[1]) and np.isfinite(x[2])
                    and np.isfinite(x[3])):
                return False
    return True
