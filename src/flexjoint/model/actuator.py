"""Actuator limits and dynamics beyond the torque saturation.

The torque limit itself stays ``Scenario.torque_limit`` (``[actuator]
torque_limit``). A digital controller enforces both limits on its command
(it knows its actuator); the motor lag acts on the plant side, unseen by the
controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._validation import non_negative, positive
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
    motor : DCMotor, optional
        A voltage-driven DC motor between the command and the plant
        (``[actuator] type = "dc-motor"``); ``None`` applies the torque itself.
    """

    rate_limit: float = math.inf
    time_constant: float = 0.0
    motor: DCMotor | None = None

    def __post_init__(self) -> None:
        rate = self.rate_limit
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
            raise ParameterError(f"actuator.rate_limit must be > 0 (inf for none), got {rate!r}")
        object.__setattr__(self, "rate_limit", float(rate))
        object.__setattr__(
            self, "time_constant", non_negative("actuator.time_constant", self.time_constant)
        )
        if self.motor is not None and not isinstance(self.motor, DCMotor):
            raise ParameterError(f"actuator.motor must be a DCMotor or None, got {self.motor!r}")

    @property
    def ideal(self) -> bool:
        """True if the actuator has no rate limit and no lag (a DC motor runs in the
        continuous engines too: it needs no sampled command)."""
        return math.isinf(self.rate_limit) and self.time_constant == 0.0


@dataclass(frozen=True)
class DCMotor:
    """A voltage-driven DC motor and gear box (``[actuator] type = "dc-motor"``).

    The torque at the motor-side shaft of the plant (4)-(5) is

    ``τ = a·V − b·θ̇``, ``a = η_g η_m K_g k_t / R_m`` (N·m/V), ``b = a·K_g·k_m``
    (N·m·s/rad, the back-EMF), ``|V| ≤ voltage_limit``.

    A controller commands torque; the drive inverts this model,
    ``V = (τ_cmd + b·ω̂)/a`` clipped to the voltage limit, with ``ω̂`` the motor
    velocity the loop knows: the true θ̇ in the continuous engines (their sensors
    are ideal); in a digital loop the backward difference of the last two motor
    readings through a first-order low-pass of ``velocity_filter`` s (its error is a
    matched disturbance the EID estimates). The voltage is held over a sample; the
    back-EMF acts continuously.

    Parameters
    ----------
    resistance : float
        Armature resistance R_m, Ω (> 0).
    torque_constant : float
        k_t, N·m/A (> 0).
    back_emf_constant : float
        k_m, V·s/rad (> 0).
    gear_ratio : float
        K_g (> 0; 1 for a direct drive).
    gear_efficiency, motor_efficiency : float
        η_g, η_m in (0, 1].
    voltage_limit : float
        |V| ≤ this, V (> 0; ``inf`` for none).
    velocity_filter : float
        Time constant of the digital drive's velocity estimate, s (≥ 0; 0 for the raw
        backward difference, whose one-count steps make torque spikes of ``b·Δ/Ts``).
    """

    resistance: float
    torque_constant: float
    back_emf_constant: float
    gear_ratio: float = 1.0
    gear_efficiency: float = 1.0
    motor_efficiency: float = 1.0
    voltage_limit: float = math.inf
    velocity_filter: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "velocity_filter", non_negative("actuator.velocity_filter", self.velocity_filter)
        )
        for name in ("resistance", "torque_constant", "back_emf_constant", "gear_ratio"):
            object.__setattr__(self, name, positive(f"actuator.{name}", getattr(self, name)))
        for name in ("gear_efficiency", "motor_efficiency"):
            value = positive(f"actuator.{name}", getattr(self, name))
            if value > 1.0:
                raise ParameterError(f"actuator.{name} must lie in (0, 1], got {value!r}")
            object.__setattr__(self, name, value)
        limit = self.voltage_limit
        if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
            raise ParameterError(
                f"actuator.voltage_limit must be > 0 (inf for none), got {limit!r}"
            )
        object.__setattr__(self, "voltage_limit", float(limit))

    @property
    def torque_per_volt(self) -> float:
        """``a = η_g η_m K_g k_t / R_m``, N·m/V."""
        return (
            self.gear_efficiency * self.motor_efficiency * self.gear_ratio
            * self.torque_constant / self.resistance
        )  # fmt: skip

    @property
    def back_emf_damping(self) -> float:
        """``b = a·K_g·k_m``, N·m·s/rad: the back-EMF's damping of θ̇ at a fixed voltage."""
        return self.torque_per_volt * self.gear_ratio * self.back_emf_constant

    @property
    def stall_torque(self) -> float:
        """``a·voltage_limit``, N·m: the most torque at rest."""
        return self.torque_per_volt * self.voltage_limit

    def voltage(self, torque: float, motor_velocity: float) -> float:
        """The drive's voltage for a commanded ``torque`` (N·m) at the known motor
        velocity (rad/s), clipped to the limit, V."""
        wanted = (torque + self.back_emf_damping * motor_velocity) / self.torque_per_volt
        return max(-self.voltage_limit, min(self.voltage_limit, wanted))

    def drive_vector(self) -> tuple[float, float]:
        """``(b, a·voltage_limit)``: what the kernels read (with :attr:`velocity_filter`)."""
        return (self.back_emf_damping, self.stall_torque)

