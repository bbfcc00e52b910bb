"""The linear error system (16)-(17) built from the nominal model."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from ..errors import DesignError
from ..model.params import PlantParameters


@dataclass(frozen=True, eq=False)
class ErrorSystem:
    """``ė = A e + B (u_e + δ)``, ``y = C e`` of (17)-(18), ``e = [e, ė, ë, e⁽³⁾]``.

    Attributes
    ----------
    A : ndarray, shape (4, 4)
        Chain of integrators with ``A[3, 2] = -K/J`` (1/s²).
    B : ndarray, shape (4, 1)
        Input matrix ``[0, 0, 0, 1]ᵀ``.
    C : ndarray, shape (4, 4)
        Identity: all four error derivatives are (estimated and) measured.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]

    @classmethod
    def from_nominal(cls, nominal: PlantParameters) -> ErrorSystem:
        """Build (17) from the nominal K and J and check it as Section III requires.

        Raises
        ------
        DesignError
            If (A, B) is not controllable or (C, A) not observable.
        """
        A = np.zeros((4, 4))
        A[0, 1] = A[1, 2] = A[2, 3] = 1.0
        A[3, 2] = -nominal.K / nominal.J
        B = np.array([[0.0], [0.0], [0.0], [1.0]])
        system = cls(A=A, B=B, C=np.eye(4))
        # the chain (17) is controllable and observable for every finite K/J; a
        # failed rank test is a conditioning failure of the numbers given
        ratio = nominal.K / nominal.J
        for ok, what, matrix in (
            (system.is_controllable(), "controllable", control.ctrb(A, B)),
            (system.is_observable(), "observable", control.obsv(A, system.C)),
        ):
            if not ok:
                raise DesignError(
                    f"the error system (17) is not numerically {what}: plant.K/plant.J = "
                    f"{ratio:.3g} 1/s² makes the rank test's matrix ill-conditioned "
                    f"(condition number {np.linalg.cond(matrix):.3g}); bring plant.K and "
                    "plant.J to within about 1e6 of each other"
                )
        return system

    def is_controllable(self) -> bool:
        """Rank test of the controllability matrix ``[B, AB, A²B, A³B]``."""
        return bool(np.linalg.matrix_rank(control.ctrb(self.A, self.B)) == self.A.shape[0])

    def is_observable(self) -> bool:
        """Rank test of the observability matrix ``[C; CA; CA²; CA³]``."""
        return bool(np.linalg.matrix_rank(control.obsv(self.A, self.C)) == self.A.shape[0])

    @property
    def B_pinv(self) -> NDArray[np.float64]:
        """``B⁺ = (BᵀB)⁻¹Bᵀ`` of (32), shape (1, 4)."""
        return np.asarray(np.linalg.solve(self.B.T @ self.B, self.B.T), dtype=np.float64)
