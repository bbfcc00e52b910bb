"""A controller as a digital loop: ``reset(q0, theta0)``, then ``tau = step(q, theta)``.

The linear part of any position-only :class:`~flexjoint.control.base.Controller`
(tracker, observer, estimator, filter and feedback for EID) is discretised
at Ts (:mod:`~flexjoint.control.discretize`); its torque law (the converter
(15) for EID) is evaluated at the samples. The k-th call of :meth:`step`
after :meth:`~DigitalController.reset` is sample time ``k·Ts``, where the
reference is evaluated.

Per sample, in this order: readings that are non-finite or beyond
``measurement_bound`` are replaced by the last good ones (and counted); the
outputs ``v`` and the demanded torque are computed; the command is limited
(rate, then magnitude) to what the actuator can do; the state advances with
the torque that acts until the next sample (this command, or the previous one
under a one-sample computation delay).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from enum import Enum

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import positive
from ..errors import ParameterError
from ..reference import Reference, SetPoint
from . import digital_layout as core
from .base import Controller
from .discretize import DiscreteLinearPart, Discretization, discretize

Array = NDArray[np.float64]

TABLE_BLOCK = 4096
"""Samples of reference tabulated at a time: the table is refilled (one
allocation) once per this many calls of :meth:`DigitalController.step`."""


class AntiWindup(Enum):
    """What the controller's estimator is told when the actuator limits the torque."""

    NONE = "none"
    """The estimator assumes the demanded torque acted (the paper's law as is)."""
    CONDITIONAL = "conditional"
    """Conditional integration: at a sample whose command was limited, the
    estimate's states (EID's filter) keep their value if their update would
    push the demand further past the limit, so δ̃ cannot wind up."""
    APPLIED_INPUT = "applied-input"
    """The estimator is fed the applied input: EID's (32) uses
    ``u_e,applied = u_e − (τ_dem − τ)·K/(IJ)``. Exact in steady saturation, but
    the deficit enters at once while its effect reaches the estimator through
    the tracker's lag: after a brief, large deficit (a start transient) δ̃ is
    kicked and the response overshoots (``docs/digital.md``)."""


MEASUREMENT_BOUND = 1e3
"""rad: by default a reading beyond it is corrupt (``measurement_bound``)."""


@dataclass(frozen=True)
class DigitalSettings:
    """How the controller runs as a digital loop.

    Parameters
    ----------
    sample_time : float
        Ts, s (> 0, ≤ 0.1).
    discretization : Discretization or None
        Of the linear part; see :mod:`~flexjoint.control.discretize`. ``None``: the
        first method whose sampled loop works at ``sample_time``, chosen when the
        controller is built (an arm file without ``discretization``).
    computation_delay : bool
        The torque computed at sample k acts from sample k+1 (one-sample delay).
    anti_windup : AntiWindup
    measurement_bound : float
        Readings with ``|angle| >`` this (rad, > 0) are treated as corrupt.
    """

    sample_time: float
    discretization: Discretization | None = Discretization.ZOH
    computation_delay: bool = False
    anti_windup: AntiWindup = AntiWindup.NONE
    measurement_bound: float = MEASUREMENT_BOUND

    def __post_init__(self) -> None:
        Ts = positive("controller.sample_time", self.sample_time)
        if Ts > 0.1:
            raise ParameterError(f"controller.sample_time must lie in (0, 0.1] s, got {Ts!r}")
        object.__setattr__(self, "sample_time", Ts)
        if self.discretization is not None and not isinstance(self.discretization,
                                                               Discretization):
            allowed = ", ".join(m.value for m in Discretization)
            raise ParameterError(f"controller.discretization must be one of {allowed}")
        if not isinstance(self.anti_windup, AntiWindup):
            allowed = ", ".join(m.value for m in AntiWindup)
            raise ParameterError(f"controller.anti_windup must be one of {allowed}")
        object.__setattr__(
            self,
            "measurement_bound",
            positive("controller.measurement_bound", self.measurement_bound),
        )


class DigitalController:
    """A :class:`Controller` discretised at ``settings.sample_time``.

    Build it with :func:`flexjoint.digital_controller`. :meth:`step` allocates
    nothing per call (the reference table is refilled once per
    :data:`TABLE_BLOCK` calls).

    Parameters
    ----------
    controller : Controller
        Position-only (reads q and θ at most).
    reference : Reference
    settings : DigitalSettings
    torque_limit : float
        |τ| ≤ this, N·m (> 0, ``inf`` for none).
    rate_limit : float
        |dτ/dt| ≤ this, N·m/s (> 0, ``inf`` for none), enforced per sample.
    """

    def __init__(
        self,
        controller: Controller,
        reference: Reference,
        settings: DigitalSettings,
        torque_limit: float = math.inf,
        rate_limit: float = math.inf,
    ) -> None:
        if controller.measures_velocity:
            raise ParameterError(
                f"controller {controller.name!r} reads velocities; a digital loop reads "
                "encoders (q, theta) only"
            )
        if not torque_limit > 0 or not rate_limit > 0:
            raise ParameterError("actuator.torque_limit and actuator.rate_limit must be > 0")
        if settings.discretization is None:
            raise ParameterError(
                "controller.discretization must be set to build a DigitalController; "
                "flexjoint.digital_controller picks the first that works at the sample time"
            )
        self.method: Discretization = settings.discretization
        """How the linear part is discretised."""
        self.controller = controller
        self.reference = reference
        self._planned = reference  # what reset() restores after set_target
        self.settings = settings
        n, m = controller.state_size, controller.n_inputs
        windup = (
            controller.windup_column
            if settings.anti_windup is AntiWindup.APPLIED_INPUT
            and controller.windup_column is not None
            else np.zeros(n)
        )
        linear = controller.linear
        self.discrete: DiscreteLinearPart = _discretized(controller, windup, settings)
        d = self.discrete
        block = np.zeros((n + 4, n + m + 2))
        block[:n, :n] = d.Phi
        block[:n, n : n + m] = d.Gamma_s[:, :m]
        block[:n, n + m :] = d.Gamma_h
        p = min(len(linear.outputs), 4)
        block[n : n + p, :n] = d.C_d[:p]
        block[n : n + p, n : n + m] = d.D_d[:p, :m]
        self._block = block
        self._xi = np.zeros(n)
        self._scratch = np.zeros(n)
        self._memory = np.zeros(core.MEMORY_SIZE)
        frozen = (
            controller.estimator_states
            if settings.anti_windup is AntiWindup.CONDITIONAL
            else (0, 0)
        )
        self._limits = np.array(
            [
                float(torque_limit),
                float(rate_limit) * settings.sample_time,
                settings.measurement_bound,
                1.0 if settings.computation_delay else 0.0,
                *map(float, frozen),
            ]
        )
        self._law = int(controller.law)
        self._ready = False
        self._k = 0
        self._table_start = 0
        self._table_end = 0
        self._tables: tuple[Array, Array, Array] = (
            np.zeros((0, n)),
            np.zeros((0, 4)),
            np.zeros((0, 5)),
        )

    # -- the real-time interface ---------------------------------------------------
    def reset(self, q0: float, theta0: float, *, table_samples: int = TABLE_BLOCK) -> None:
        """Start at sample 0 from the first readings ``q0``, ``theta0`` (rad).

        ``table_samples``: how many samples of reference to tabulate now (a
        whole run for the sampled-data engine; later blocks are added as needed).
        """
        q0 = float(q0)
        theta0 = float(theta0)
        if not (math.isfinite(q0) and math.isfinite(theta0)):
            raise ParameterError(f"reset needs finite angles, got q0={q0!r}, theta0={theta0!r}")
        self.reference = self._planned
        r0 = self.reference.evaluate(0.0)[:, 0]
        x0 = self.controller.initial_state(q0, theta0, r0)
        self._xi[:] = self.discrete.discrete_state(x0, self._sampled_inputs(q0, theta0, r0))
        self._memory[:] = 0.0
        self._memory[core.HELD_Q] = q0
        self._memory[core.HELD_THETA] = theta0
        self._k = 0
        self._ready = True
        self.fill_tables(0, max(1, table_samples))

    def step(self, q: float, theta: float) -> float:
        """Torque command for readings ``q``, ``theta`` (rad) at sample ``k``, N·m.

        Non-finite or out-of-bound readings are replaced by the last good ones;
        the command is finite and within the torque and rate limits.
        """
        k = self._k
        if k >= self._table_end:
            if not self._ready:
                raise ParameterError("step before reset: call reset(q0, theta0) first")
            self.fill_tables(k, TABLE_BLOCK)
        return self._advance(q, theta, k - self._table_start, self._tables)

    def _advance(
        self, q: float, theta: float, row: int, tables: tuple[Array, Array, Array]
    ) -> float:
        """One sample of the compiled update on row ``row`` of ``tables``."""
        try:
            tau: float = self._compiled_step()(
                q, theta, row, self._block, self._xi, self._scratch, tables, self._law,
                self.controller.law_params, self._limits, self._memory,
            )  # fmt: skip
        except Exception:  # the compiled step's own typing error: name the argument instead
            for name, value in (("q", q), ("theta", theta)):
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ParameterError(
                        f"step needs real numbers q, theta (rad); {name} is "
                        f"{type(value).__name__}"
                    ) from None
            raise
        self._k += 1
        return tau

    def set_target(self, q_target: float) -> None:
        """A new set-point ``q_target`` (rad) from the next sample on.

        The controller then reads the reference ``[q_target, 0, 0, 0, 0]`` at every
        sample, as a :class:`~flexjoint.reference.SetPoint` scenario does; its state
        carries on, so the move starts from where the loop is. :meth:`reset`
        restores the scenario's reference. The exported C's ``fj_set_target``.
        """
        if isinstance(q_target, bool) or not isinstance(q_target, int | float):
            raise ParameterError(f"set_target needs a real q_target (rad), got {q_target!r}")
        bound = self.settings.measurement_bound
        if not (math.isfinite(q_target) and abs(q_target) <= bound):
            raise ParameterError(
                f"set_target needs a finite q_target within ±{bound:g} rad (the measurement "
                f"bound), got {q_target!r}"
            )
        if not self._ready:
            raise ParameterError("set_target before reset: call reset(q0, theta0) first")
        self.reference = SetPoint(float(q_target))
        self.fill_tables(self._k, TABLE_BLOCK)

    def step_reference(self, q: float, theta: float, r: ArrayLike) -> float:
        """Torque command for readings ``q``, ``theta`` (rad) with the caller's reference.

        ``r`` holds q_d and its first four derivatives at this sample (rad, rad/s,
        ..., rad/s⁴), from the caller's own motion planner, in place of the
        scenario's reference. A reference with an entry that is not finite is not
        used: the sample reads the scenario's (or :meth:`set_target`'s) reference
        and counts a fault in :attr:`events`. The exported C's ``fj_step_reference``.
        """
        row = np.asarray(r, dtype=float)
        if row.shape != (5,):
            raise ParameterError(
                "step_reference needs r = [q_d and its four derivatives] (5 numbers), "
                f"got shape {row.shape}"
            )
        if not np.all(np.isfinite(row)):
            self._memory[core.FAULTS] += 1.0
            return self.step(q, theta)
        if not self._ready:
            raise ParameterError("step before reset: call reset(q0, theta0) first")
        return self._advance(q, theta, 0, self._reference_tables(row[:, None]))

    @staticmethod
    def _compiled_step():  # type: ignore[no-untyped-def]
        """The compiled sample update, loaded on the first step (not on import)."""
        from .digital_step import digital_step

        return digital_step

    # -- inspection ----------------------------------------------------------------
    @property
    def sample_time(self) -> float:
        """Ts, s."""
        return self.settings.sample_time

    @property
    def sample_index(self) -> int:
        """Index k of the next call of :meth:`step` (its time is ``k·Ts``)."""
        return self._k

    @property
    def labels(self) -> tuple[str, ...]:
        """Labels of :attr:`state` (``z1..z4, e_hat1..4, filter…`` for EID)."""
        return self.controller.linear.states

    @property
    def state(self) -> Array:
        """Continuous-time controller state at the next sample (a copy).

        ``x = M ξ + S s`` with the last readings and the next sample's reference;
        ξ itself for ``zoh``.
        """
        return self.state_with(self._memory[core.HELD_Q], self._memory[core.HELD_THETA])

    def state_with(self, q: float, theta: float) -> Array:
        """Continuous-time state at the next sample if its readings are ``q``, ``theta``.

        Equal to :attr:`state` for ``zoh``; ``foh`` and ``tustin`` states at a
        sample depend on that sample's inputs (``x = M ξ + S s``).
        """
        r = self.reference.evaluate(self._k * self.sample_time)[:, 0]
        return self.discrete.continuous_state(self._xi, self._sampled_inputs(q, theta, r))

    def signal(self, label: str) -> float:
        """One entry of :attr:`state` by label, e.g. ``"z2"`` (the tracker's q̇)."""
        return float(self.state[self.labels.index(label)])

    @property
    def outputs(self) -> Array:
        """The linear outputs ``v`` of the last sample (``u_e, z2, z3, δ̃`` for EID)."""
        return self._memory[core.OUTPUTS : core.OUTPUTS + 4].copy()

    @property
    def estimate(self) -> float:
        """The disturbance estimate of the last sample (δ̃ of EID, rad/s⁴), NaN if none."""
        name = self.controller.estimate_output
        if name is None:
            return math.nan
        return float(self._memory[core.OUTPUTS + self.controller.linear.outputs.index(name)])

    @property
    def computation_delay(self) -> bool:
        """The torque computed at a sample acts from the next one."""
        return self.settings.computation_delay

    @property
    def events(self) -> dict[str, int]:
        """Counts since :meth:`reset`: replaced readings, limited commands, faults."""
        mem = self._memory
        return {
            "held_q": int(mem[core.BAD_Q]),
            "held_theta": int(mem[core.BAD_THETA]),
            "limited": int(mem[core.LIMITED]),
            "faults": int(mem[core.FAULTS]),
        }

    # -- for the sampled-data engine -----------------------------------------------
    def fill_tables(self, first: int, count: int) -> None:
        """Tabulate the reference's parts for samples ``first .. first+count−1``."""
        r = self.reference.evaluate(np.arange(first, first + count) * self.sample_time)
        self._tables = self._reference_tables(r)
        self._table_start = first
        self._table_end = first + count

    def _reference_tables(self, r: Array) -> tuple[Array, Array, Array]:
        """``(Γ_r r, reference part of v, r)`` of the reference samples ``r`` (5, count)."""
        d, ctrl = self.discrete, self.controller
        m = ctrl.n_inputs
        drive = np.ascontiguousarray((d.Gamma_s[:, m:] @ r).T)
        out = ctrl.output_drive(r)[:, :4].copy()
        # the reference's feed-through added by the discretisation (C S_r; zero for zoh)
        shift = d.D_d[:, m:] - ctrl.linear.D[:, m + 1 :]
        p = min(shift.shape[0], 4)
        out[:, :p] += (shift[:p] @ r).T
        return drive, np.ascontiguousarray(out), np.ascontiguousarray(r.T)

    @property
    def tables(self) -> tuple[Array, Array, Array]:
        """``(Γ_r r, reference part of v, r)`` tabulated from sample :attr:`table_start`."""
        return self._tables

    def to_statespace(self) -> control.StateSpace:
        """The discretised linear part as a python-control system with ``dt = Ts``.

        ``ξ[k+1] = Φ ξ + Γ_s s + Γ_h h``, ``v = C_d ξ + D_d s``: inputs the sampled
        signals (measurements, features, reference) then the held ones (``tau``,
        ``deficit``); outputs the linear outputs ``v``.
        """
        d, c = self.discrete, self.controller
        labels = c.linear.inputs
        m = c.n_inputs
        held = d.Gamma_h.shape[1]
        return control.ss(
            d.Phi,
            np.hstack([d.Gamma_s, d.Gamma_h]),
            d.C_d,
            np.hstack([d.D_d, np.zeros((d.D_d.shape[0], held))]),
            dt=self.sample_time,
            inputs=[*labels[:m], *labels[m + 1 :], "tau", "deficit"][: d.Gamma_s.shape[1] + held],
            outputs=list(c.linear.outputs),
            states=list(c.linear.states),
            name=f"{c.name}_digital",
        )

    @property
    def limits(self) -> Array:
        """``[torque limit, rate limit · Ts, measurement bound, delay, first, last]``
        (a copy; see :func:`~flexjoint.control.digital_step.digital_step`)."""
        return self._limits.copy()

    @property
    def block(self) -> Array:
        """``[[Φ, Γ_y, Γ_τ, Γ_w], [C_d, D_y, 0, 0]]`` of the update (a copy)."""
        return self._block.copy()

    @property
    def table_start(self) -> int:
        """Sample index of the first row of :attr:`tables`."""
        return self._table_start

    def kernel_arguments(self) -> tuple[object, ...]:
        """``(block, ξ, scratch, tables, law, law_params, limits, memory)`` for the engine."""
        return (
            self._block, self._xi, self._scratch, self._tables, self._law,
            self.controller.law_params, self._limits, self._memory,
        )  # fmt: skip

    def _sampled_inputs(self, q: float, theta: float, r: Array) -> Array:
        return np.concatenate([self.controller.measured_inputs(q, theta), r])


_DISCRETE: weakref.WeakKeyDictionary[Controller, dict[tuple[object, ...], DiscreteLinearPart]]
_DISCRETE = weakref.WeakKeyDictionary()


def _discretized(
    controller: Controller, windup: Array, settings: DigitalSettings
) -> DiscreteLinearPart:
    """The discrete linear part, computed once per controller, Ts, method and rule."""
    key = (settings.sample_time, settings.discretization, windup.tobytes())
    cache = _DISCRETE.setdefault(controller, {})
    if key not in cache:
        linear, m = controller.linear, controller.n_inputs
        cache[key] = discretize(
            linear.A,
            np.hstack([controller.B_meas, controller.B_ref]),
            np.column_stack([controller.b_tau, windup]),
            linear.C,
            np.hstack([linear.D[:, :m], linear.D[:, m + 1 :]]),
            settings.sample_time,
            settings.discretization or Discretization.ZOH,  # set: checked by the controller
        )
    return cache[key]
