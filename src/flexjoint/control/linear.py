"""A controller's linear part: ``ẋ = A x + B w``, ``v = C x + D w`` with labelled signals."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class LinearPart:
    """LTI block of a controller.

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
        Inputs ``w`` named by :attr:`inputs`.
    C : ndarray, shape (p, n)
        Outputs named by :attr:`outputs`.
    states, inputs, outputs : tuple of str
        Labels.
    D : ndarray, shape (p, m), optional
        Feed-through; zeros (strictly proper) if omitted.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    D: NDArray[np.float64] = None  # type: ignore[assignment]  # zeros, set below

    def __post_init__(self) -> None:
        n, m, p = len(self.states), len(self.inputs), len(self.outputs)
        if self.D is None:
            object.__setattr__(self, "D", np.zeros((p, m)))
        shapes = (self.A.shape, self.B.shape, self.C.shape, self.D.shape)
        if shapes != ((n, n), (n, m), (p, n), (p, m)):
            raise ValueError(
                f"LinearPart shapes A{self.A.shape} B{self.B.shape} C{self.C.shape} "
                f"D{self.D.shape} do not match {n} states, {m} inputs, {p} outputs"
            )
