"""Torque laws: the static map from a controller's linear outputs to motor torque.

Every controller in flexjoint is a linear part plus one of these maps (see
:class:`~flexjoint.control.base.Controller`). The maps themselves are compiled
in :mod:`flexjoint.control.law_kernel`, one source for the simulation kernels
and the Python-level controller; this module names them without loading numba.
"""

from __future__ import annotations

from enum import IntEnum


class TorqueLaw(IntEnum):
    """Which static map turns the linear outputs ``v`` into torque.

    ``p`` starts with the converter constants ``[IJ/K, K, I, mgL/J]`` of the
    nominal model for every law but ``LINEAR``.
    """

    LINEAR = 0
    """``τ = v[0]`` (PD, ESO/ADRC)."""
    CONVERTER = 1
    """Converter (15) with ``u_e = v[0]``, ``z2 = v[1]``, ``z3 = v[2]`` (EID, FL with tracker)."""
    SLIDING = 2
    """``u_e = v[0] − p[4]·sat(v[3]/p[5])`` (boundary layer p[5]), then the converter."""
    ORACLE = 3
    """Exact feedback linearisation from the measured q, θ, q̇, θ̇ (nominal model):
    ``u_e = p[4:8]·e`` with the exact error derivatives, then the converter;
    ``p[8] = mgL/J``, ``p[9] = K/J``."""
