"""Observer gain K_l (20)-(24) and state-feedback gain K_f (41)-(44)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import positive
from ..errors import DesignError, ParameterError
from .error_system import ErrorSystem


class ObserverWeighting(Enum):
    """How the weights of the dual LQR (21) are read.

    The paper's printed eig(A − K_l C) in (51) and (56) are reproduced only by
    :attr:`SWAPPED`; :attr:`LITERAL` is (21)-(23) as typeset.
    """

    SWAPPED = "swapped"
    """State weight ``ρ R1``, input weight ``Q1``: ``A S + S Aᵀ − S Cᵀ Q1⁻¹ C S + ρ R1 = 0``,
    ``K_l = ½ (Q1⁻¹ C S)ᵀ``. Reproduces the printed eigenvalues to 4 decimals."""
    LITERAL = "literal"
    """State weight ``ρ Q1``, input weight ``R1`` as in (23): the poles land near −27386
    with the paper's numbers."""


@dataclass(frozen=True)
class ObserverWeights:
    """Weights of the dual LQR (21) for the observer gain.

    Parameters
    ----------
    rho : float
        Scalar ρ of (21) (> 0); larger means a faster observer (47).
    q1 : float
        ``Q1 = q1 · I4`` (> 0).
    r1 : float
        ``R1 = r1 · I4`` (> 0).
    weighting : ObserverWeighting
        Reading of (21)-(23); see :class:`ObserverWeighting`.
    """

    rho: float
    q1: float = 3000.0
    r1: float = 1.0
    weighting: ObserverWeighting = ObserverWeighting.SWAPPED

    def __post_init__(self) -> None:
        for name in ("rho", "q1", "r1"):
            object.__setattr__(self, name, positive(f"observer.{name}", getattr(self, name)))
        if not isinstance(self.weighting, ObserverWeighting):
            allowed = ", ".join(w.value for w in ObserverWeighting)
            raise ParameterError(
                f"observer.weighting must be one of {allowed}, got {self.weighting!r}"
            )


@dataclass(frozen=True)
class FeedbackWeights:
    """Weights of the LQR (42): ``Q2 = q2 · W`` and scalar ``R2 = r2`` (both > 0).

    ``W = I4`` (the paper's) unless ``bandwidth`` ω is given, then
    ``W = diag(ω⁶, ω⁴, ω², 1)``. With ``W = I`` raising q2 speeds up one pole
    only: three stay near |s| = 1 rad/s, the roots of 1 − s² + s⁴ − s⁶ (the
    cheap-control limit of a chain weighted equally in e and its derivatives).
    Weighting e_k by ω^(4−k) moves that limit to |s| ≈ ω.
    """

    q2: float
    r2: float = 1.0
    bandwidth: float | None = None

    def __post_init__(self) -> None:
        for name in ("q2", "r2"):
            object.__setattr__(self, name, positive(f"feedback.{name}", getattr(self, name)))
        if self.bandwidth is not None:
            object.__setattr__(self, "bandwidth", positive("feedback.bandwidth", self.bandwidth))

    def state_weight(self) -> NDArray[np.float64]:
        """``Q2``, shape (4, 4)."""
        w = 1.0 if self.bandwidth is None else self.bandwidth
        return self.q2 * np.diag([w**6, w**4, w**2, 1.0])


def observer_gain(system: ErrorSystem, weights: ObserverWeights) -> NDArray[np.float64]:
    """Observer gain K_l of (23) from the dual LQR (20)-(22).

    Parameters
    ----------
    system : ErrorSystem
        The nominal error system (17).
    weights : ObserverWeights
        ρ, Q1, R1 and the reading of (21).

    Returns
    -------
    ndarray, shape (4, 4)
        ``K_l`` with ``A − K_l C`` Hurwitz (Lemma 1 with (24)).
    """
    n = system.A.shape[0]
    p = system.C.shape[0]
    if weights.weighting is ObserverWeighting.SWAPPED:
        state_weight = weights.rho * weights.r1 * np.eye(n)
        input_weight = weights.q1 * np.eye(p)
    else:
        state_weight = weights.rho * weights.q1 * np.eye(n)
        input_weight = weights.r1 * np.eye(p)
    S1 = _care(system.A.T, system.C.T, state_weight, input_weight, "observer (23)")
    return np.asarray(0.5 * np.linalg.solve(input_weight, system.C @ S1).T, dtype=np.float64)


def feedback_gain(system: ErrorSystem, weights: FeedbackWeights) -> NDArray[np.float64]:
    """State-feedback gain K_f of (44): ``K_f = −R2⁻¹ Bᵀ S2``.

    Returns
    -------
    ndarray, shape (1, 4)
        ``K_f`` with ``A + B K_f`` Hurwitz.
    """
    R2 = np.array([[weights.r2]])
    S2 = _care(system.A, system.B, weights.state_weight(), R2, "feedback (43)")
    return np.asarray(-np.linalg.solve(R2, system.B.T @ S2), dtype=np.float64)


def _care(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    Q: NDArray[np.float64],
    R: NDArray[np.float64],
    what: str,
) -> NDArray[np.float64]:
    try:
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the Riccati equation of the {what} has no stabilising solution: {exc}"
        ) from exc
    if not np.all(np.isfinite(S)):
        raise DesignError(f"the Riccati equation of the {what} returned a non-finite solution")
    return np.asarray(S, dtype=float)
