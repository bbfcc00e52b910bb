"""A controller's linear part: ``ẋ = A x + B w``, ``v = C x`` with labelled signals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class LinearPart:
    """Strictly proper LTI block of a controller.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
        Inputs ``w`` named by :attr:`inputs`.
    C : ndarray, shape (p, n)
        Outputs named by :attr:`outputs`.
    states, inputs, outputs : tuple of str
        Labels.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def __post_init__(self) -> None:
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        if self.A.shape != (n, n) or self.B.shape != (n, m) or self.C.shape != (p, n):
            raise ValueError(
                f"LinearPart shapes A{self.A.shape} B{self.B.shape} C{self.C.shape} "
                f"do not match {n} states, {m} inputs, {p} outputs"
            )

    def block_transposed(self) -> NDArray[np.float64]:
        """``[[A, B], [C, 0]]ᵀ`` acting on ``[x; w]``, C-contiguous, for the compiled kernel."""
        n, m = self.B.shape
        full = np.zeros((n + self.C.shape[0], n + m))
        full[:n, :n] = self.A
        full[:n, n:] = self.B
        full[n:, :n] = self.C
        return np.ascontiguousarray(full.T)
