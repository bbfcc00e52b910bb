"""Actuator limits and dynamics beyond the torque saturation.

The torque limit itself stays ``Scenario.torque_limit`` (``[actuator]
torque_limit``). A digital controller enforces both limits on its command
(it knows its actuator); the motor lag acts on the plant side, unseen by the
controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validation import non_negative
from ..errors import ParameterError


@dataclass(frozen=True)
class ActuatorDynamics:
    """Rate limit and first-order lag of the motor torque.

    Parameters
    ----------
    rate_limit : float
        |dτ/dt| ≤ this, N·m/s (> 0; ``inf`` for none). Enforced on the command
        sample by sample: ``|τ_k − τ_{k−1}| ≤ rate_limit · Ts``.
    time_constant : float
        Motor lag ``T_m τ̇_m = τ_cmd − τ_m``, s (≥ 0; 0 for none), integrated
        exactly between samples.
    """

    rate_limit: float = math.inf
    time_constant: float = 0.0

    def __post_init__(self) -> None:
        rate = self.rate_limit
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
            raise ParameterError(f"actuator.rate_limit must be > 0 (inf for none), got {rate!r}")
        object.__setattr__(self, "rate_limit", float(rate))
        object.__setattr__(
            self, "time_constant", non_negative("actuator.time_constant", self.time_constant)
        )

    @property
    def ideal(self) -> bool:
        """True if the actuator has no rate limit and no lag."""
        return math.isinf(self.rate_limit) and self.time_constant == 0.0
