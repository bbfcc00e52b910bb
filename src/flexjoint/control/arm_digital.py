"""An arm controller as a digital loop: ``reset(q0, theta0)``, then ``tau = step(q, theta)``.

The stacked linear part of an :class:`~flexjoint.control.arm_base.ArmController`
is discretised at Ts (:func:`~flexjoint.control.discretize.discretize`: the
angles and the reference are sampled, the torque is held); its law (the
arm's converter or the linear law with its feed-forward) is evaluated at the
samples. The Kalman-derivative law's inputs ``a`` and ``j``
(:data:`~flexjoint.control.arm_base.ARM_FEATURES`) depend on the controller's
state: they are evaluated at each sample from the readings and the state and
held until the next, like the torque. The k-th call of
:meth:`ArmDigitalController.step` after :meth:`~ArmDigitalController.reset` is
sample time ``k·Ts``.

Per sample: readings that are not finite or beyond ±``measurement_bound`` rad
(default :data:`MEASUREMENT_BOUND`) are replaced by the last good ones (and are
counted); the law's torques are computed and limited, per joint, in rate to the
last command ± ``rate_limit``·Ts and then to ``±torque_limit``; the state advances
with the torque that acts until the next sample (this command, or the previous
one under a one-sample computation delay). Under the applied-input anti-windup
rule (:class:`~flexjoint.control.digital.AntiWindup`) the EID estimators (32)
also see the input deficit the limits left, ``δu = (diag(I/K) M(q))⁻¹
(τ_demanded − τ)`` in the converter's (15) input, so that δ̃ does not wind up
on what the actuator could not apply: the single link's rule with the arm's
inertia matrix in place of its one inertia.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validation import positive
from ..errors import ParameterError
from ..reference import Reference
from .arm_base import (
    ACCELERATION,
    CHAIN_INPUTS,
    CHAIN_OUTPUTS,
    D1_RATE,
    GRAVITY,
    JERK,
    ArmController,
    ArmLaw,
    arm_converter,
)
from .arm_digital_step import (
    BAD_Q,
    BAD_THETA,
    HELD_ROWS,
    Q_HELD,
    THETA_HELD,
    arm_digital_step,
    arm_start_state,
)
from .arm_kernel_records import ArmDiscreteParts, ArmStepArguments, sparse_rows
from .arm_law_kernel import workspace
from .digital import MEASUREMENT_BOUND as DEFAULT_BOUND
from .digital import AntiWindup
from .discretize import DiscreteLinearPart, Discretization, discretize
from .reference_form import packed, reference_model, reference_table

Array = NDArray[np.float64]
SAMPLED = (0, 1, 3, 4, 5, 6, 7, GRAVITY)
"""Columns of the per-joint inputs that are sampled: q, θ, the reference and ``g̃(q)``."""
HELD = 2
"""The per-joint column held between samples: the torque."""
BLOCK = 4096
"""Samples of reference tabulated at a time."""
MEASUREMENT_BOUND = DEFAULT_BOUND
"""rad: a reading beyond it is corrupt (the single-link ``measurement_bound`` default)."""


class ArmDigitalController:
    """The arm controller at sample time Ts; see the module docstring.

    Parameters
    ----------
    controller : ArmController
    references : sequence of Reference
        One per joint, evaluated at the samples.
    sample_time : float
        Ts, s (> 0, ≤ 0.1).
    discretization : Discretization
    computation_delay : bool
        The torque computed at sample k acts from sample k+1.
    torque_limit : float
        Per-joint limit, N·m (> 0; inf for none).
    measurement_bound : float
        Readings with ``|angle| >`` this (rad, > 0) are corrupt, as a single link's
        ``[controller] measurement_bound``.
    rate_limit : float
        Per-joint torque rate limit, N·m/s (> 0; inf for none).
    anti_windup : AntiWindup
        ``none`` or ``applied-input``, which acts on the chains whose single-link
        controller has the rule's input column (the tracker's EID chains; on a single
        link, as here, the other controllers ignore the rule). ``conditional`` holds the
        estimate while its update pushes the one torque past the limit; an arm's
        converter mixes every joint's estimate into each torque, so it is refused.
    """

    def __init__(
        self,
        controller: ArmController,
        references: Sequence[Reference],
        sample_time: float,
        discretization: Discretization = Discretization.FOH,
        computation_delay: bool = False,
        torque_limit: float = math.inf,
        measurement_bound: float = MEASUREMENT_BOUND,
        rate_limit: float = math.inf,
        anti_windup: AntiWindup = AntiWindup.NONE,
    ) -> None:
        Ts = positive("controller.sample_time", sample_time)
        if Ts > 0.1:
            raise ParameterError(f"controller.sample_time must lie in (0, 0.1] s, got {Ts!r}")
        if len(references) != controller.n:
            raise ParameterError(
                f"references must hold one entry per joint ({controller.n}), got {len(references)}"
            )
        self.controller = controller
        self.references = tuple(references)
        self.computation_delay = bool(computation_delay)
        self.torque_limit = (
            positive("torque_limit", torque_limit) if math.isfinite(torque_limit) else math.inf
        )
        self.measurement_bound = positive("controller.measurement_bound", measurement_bound)
        self.rate_limit = (
            positive("actuator.rate_limit", rate_limit) if math.isfinite(rate_limit) else math.inf
        )
        windup = controller.windup_matrix()
        self.anti_windup = _arm_rule(anti_windup, controller, windup)
        n = controller.n
        sampled = [CHAIN_INPUTS * i + c for i in range(n) for c in SAMPLED]
        torque = [CHAIN_INPUTS * i + HELD for i in range(n)]
        self._features = controller.law is ArmLaw.KALMAN_CONVERTER
        features = ([CHAIN_INPUTS * i + c for c in (ACCELERATION, JERK) for i in range(n)]
                    if self._features else [])
        held = controller.B[:, torque + features]
        self._windup = self.anti_windup is AntiWindup.APPLIED_INPUT
        if self._windup:
            held = np.hstack([held, windup])
        self.discrete: DiscreteLinearPart = discretize(
            controller.A, controller.B[:, sampled], held,
            controller.C, controller.D[:, sampled], Ts, discretization,
        )  # fmt: skip
        self._D_features = controller.D[:, features]
        if np.any(controller.D[:, torque] != 0.0):
            raise ParameterError(f"{controller.name} feeds its own torque through: not causal")
        self._xi = np.zeros(controller.state_size)
        self._held = np.zeros((HELD_ROWS, n))  # arm_digital_step's rows
        self._limits = np.array([self.torque_limit, self.rate_limit * Ts,
                                 1.0 if self._windup else 0.0])  # fmt: skip
        self._k = -1
        self._table = np.zeros((n, 5, 0))
        self._ff = np.zeros((n, 0))
        self._table_first = 0
        d = self.discrete
        self._disc = ArmDiscreteParts(*(sparse_rows(a) for a in (
            d.Phi, d.Gamma_s, d.Gamma_h, d.M, d.S)))
        self._ctrl = controller.kernel_parts()
        self._start_S = np.ascontiguousarray(d.S)
        self._ws = (*workspace(n, controller.state_size), np.zeros(len(sampled)),
                    np.zeros(controller.state_size), np.zeros(d.Gamma_h.shape[1]))  # fmt: skip
        self._out = np.zeros(n)
        try:  # the exported C's arithmetic, so that the export computes these torques
            self._forms: tuple[Any, ...] | None = tuple(packed(reference_model(r))
                                                        for r in self.references)
        except ParameterError:
            self._forms = None
        self.start_map = affine_start(controller)
        """``E`` with ``x(0) = E [q0 (n), θ0 (n), r0 (n × 5, row by row), 1]``."""
        self.start_inverse = np.ascontiguousarray(np.linalg.inv(d.M))
        """``M⁻¹``: ``ξ(0) = M⁻¹ (x(0) − S s(0))``."""

    @property
    def limits(self) -> Array:
        """``[torque limit (N·m), rate limit · Ts (N·m), 1 under the applied-input rule
        else 0]``, as the compiled step reads them (a copy)."""
        return self._limits.copy()

    @property
    def events(self) -> dict[str, int]:
        """Counts since :meth:`reset`, as a single link's controller names them: the
        replaced link (``held_q``) and motor (``held_theta``) readings."""
        return {"held_q": int(self._held[BAD_Q, 0]), "held_theta": int(self._held[BAD_THETA, 0])}

    @property
    def method(self) -> Discretization:
        """How the linear part is discretised."""
        return self.discrete.method

    @property
    def replaced_readings(self) -> int:
        """How many readings were not finite (or beyond ±``measurement_bound`` rad) and
        were replaced by the last good ones since :meth:`reset`."""
        return int(self._held[BAD_Q, 0] + self._held[BAD_THETA, 0])

    @property
    def sample_time(self) -> float:
        """Ts, s."""
        return self.discrete.sample_time

    def _reference(self, k: int) -> Array:
        """The references at sample ``k``, (n, 5), from a table refilled every
        :data:`BLOCK` samples."""
        if not self._table_first <= k < self._table_first + self._table.shape[2]:
            if self._forms is None:  # no closed form (a resonant sinusoid): numpy's
                times = (k + np.arange(BLOCK)) * self.sample_time
                table = np.stack([r.evaluate(times) for r in self.references])
            else:
                table = np.zeros((self.controller.n, 5, BLOCK))
                for i, form in enumerate(self._forms):
                    reference_table(*form, k, BLOCK, self.sample_time, table[i])  # type: ignore[call-arg]
            self._table = np.ascontiguousarray(table)
            self._ff = np.ascontiguousarray(self.controller.feedforward_table(self._table))
            self._table_first = k
        return np.ascontiguousarray(self._table[:, :, k - self._table_first])

    def sampled(self, q: Array, theta: Array, r: Array) -> Array:
        """The sampled inputs ``s`` (per joint q, θ, the reference, ``g̃(q)``) at one sample."""
        return np.asarray(
            self.controller.measured_inputs(q, theta, np.zeros(self.controller.n), r)
            .reshape(self.controller.n, CHAIN_INPUTS)[:, list(SAMPLED)]
            .ravel()
        )

    def evaluate(self, xi: Array, q: Array, theta: Array, r: Array) -> tuple[Array, Array, Array]:
        """``(τ, s, f)`` at one sample from the discrete state ``xi``, the readings and the
        references (n, 5): the limited torques, the sampled inputs and the held
        features (``[a, j]`` per joint for the Kalman-derivative law, else empty)."""
        c, d = self.controller, self.discrete
        s = self.sampled(q, theta, r)
        x = d.continuous_state(xi, s)
        f = np.concatenate(c.link_features(q, theta, x)) if self._features else np.zeros(0)
        v = (d.C_d @ xi + d.D_d @ s + self._D_features @ f).reshape(c.n, CHAIN_OUTPUTS)
        tau = np.clip(self.law(v, x, q, theta, r, f), -self.torque_limit, self.torque_limit)
        return tau, s, f

    def advance(self, xi: Array, s: Array, acting: Array, f: Array) -> Array:
        """``ξ`` at the next sample under the torques ``acting`` and the held features (no
        input deficit: the limits do not act)."""
        d = self.discrete
        deficit = np.zeros(self.controller.n if self._windup else 0)
        return np.asarray(d.Phi @ xi + d.Gamma_s @ s
                          + d.Gamma_h @ np.concatenate([acting, f, deficit]))  # fmt: skip

    def reset(self, q0: Sequence[float] | Array, theta0: Sequence[float] | Array) -> None:
        """Start at sample 0 from the first readings (rad, one per joint)."""
        q, theta = self._readings(q0, theta0, initial=True)
        r0 = self._reference(0)
        z = np.concatenate([q, theta, r0.ravel(), [1.0]])
        self._xi = np.zeros(self.controller.state_size)
        arm_start_state(self.start_map, z, self._start_S, self.sampled(q, theta, r0),
                        self.start_inverse, self._xi)  # fmt: skip
        self._held[:] = 0.0
        self._held[Q_HELD], self._held[THETA_HELD] = q, theta
        self._k = 0

    def step(self, q: Sequence[float] | Array, theta: Sequence[float] | Array) -> Array:
        """Torque commands, N·m (one per joint), for the readings at sample ``k``: the
        compiled update :func:`~flexjoint.control.arm_digital_step.arm_digital_step`."""
        if self._k < 0:
            raise ParameterError("step before reset: call reset(q0, theta0) first")
        q_k, theta_k = self._readings(q, theta, initial=False)
        self._reference(self._k)  # the tables hold sample k
        arm_digital_step(q_k, theta_k, self._k - self._table_first, self._xi, self._held,
                         self._disc, self._ctrl, self.controller.converter_constants(),
                         self._table, self._ff, self._limits, self.computation_delay,
                         self.measurement_bound, self._ws, self._out)  # fmt: skip
        self._k += 1
        return self._out.copy()

    def reference_samples(self, samples: int) -> Array:
        """The references at samples ``0 … samples − 1``, (n, 5, samples), built block by
        block as :meth:`step` builds them, so the values are the same; they depend on the
        references and Ts only."""
        blocks = []
        for first in range(0, samples, BLOCK):
            self._reference(first)
            blocks.append(self._table)
        return np.ascontiguousarray(np.concatenate(blocks, axis=2)[:, :, :samples])

    def kernel_arguments(self, samples: int, reference: Array | None = None) -> ArmStepArguments:
        """After :meth:`reset`: the arguments of
        :func:`~flexjoint.control.arm_digital_step.arm_digital_step` after the readings and
        the column, with the reference tables of samples ``0 … samples − 1``
        (``reference``: :meth:`reference_samples`'s, kept from an earlier run of the
        same references and Ts, or built here). The state arrays are this controller's:
        a compiled loop over them advances it; then :meth:`advanced` records how many
        samples it ran."""
        if self._k != 0:
            raise ParameterError("kernel_arguments needs a controller just reset")
        if reference is None:
            reference = self.reference_samples(samples)
        elif reference.shape != (self.controller.n, 5, samples):
            raise ParameterError(
                f"kernel_arguments: reference must have shape ({self.controller.n}, 5, "
                f"{samples}), got {reference.shape}"
            )
        ref = np.array(reference, dtype=np.float64, order="C")  # writable: the kernels' type
        ff = np.ascontiguousarray(np.concatenate(  # per block, as step() computes it
            [self.controller.feedforward_table(ref[:, :, first : first + BLOCK])
             for first in range(0, samples, BLOCK)], axis=1))  # fmt: skip
        return ArmStepArguments(self._xi, self._held, self._disc, self._ctrl,
                                self.controller.converter_constants(), ref, ff,
                                self._limits, self.computation_delay,
                                self.measurement_bound, self._ws, self._out)

    def advanced(self, samples: int) -> None:
        """A compiled loop on :meth:`kernel_arguments` ran ``samples`` samples."""
        self._k = samples

    def law(
        self, v: Array, x: Array, q: Array, theta: Array, r: Array, f: Array | None = None
    ) -> Array:
        """Torques before the limit, N·m, from the outputs ``v`` (n, 4), the continuous
        state ``x``, the readings, the references (n, 5) and the held features ``f`` at a
        sample."""
        c = self.controller
        if c.law is ArmLaw.LINEAR:
            return np.asarray(v[:, 0] + c.feedforward_table(r[:, :, None])[:, 0])
        X = x.reshape(c.n, c.chain_states)
        constants = c.converter_constants()
        if c.law is ArmLaw.KALMAN_CONVERTER:
            if f is None:
                raise ValueError("the Kalman-derivative law needs the held features")
            z4 = f[c.n :] + X[:, D1_RATE] * c.decoupling / constants.K  # j + ḋ̂1/J
        else:
            z4 = X[:, 3]
        return arm_converter(c.equivalent_input(v), v[:, 1], v[:, 2], z4, q, theta, r,
                             *constants, c.decoupling)

    def _readings(
        self, q: Sequence[float] | Array, theta: Sequence[float] | Array, initial: bool
    ) -> tuple[Array, Array]:
        n = self.controller.n
        values = []
        for name, reading in (("q", q), ("theta", theta)):
            try:
                array = np.array(reading, dtype=float).reshape(-1)  # a copy: repaired below
            except (TypeError, ValueError):
                raise ParameterError(
                    f"{name} must be {n} real numbers (rad), got {reading!r}"
                ) from None
            if array.shape != (n,):
                raise ParameterError(f"{name} must hold {n} angles (rad), got {array.size}")
            values.append(array)
        q_k, theta_k = values
        if initial:
            if not (np.all(np.isfinite(q_k)) and np.all(np.isfinite(theta_k))):
                raise ParameterError("reset needs finite angles")
            return q_k, theta_k
        return q_k, theta_k  # the compiled step replaces bad readings


def _arm_rule(rule: AntiWindup, controller: ArmController, windup: Array) -> AntiWindup:
    """``rule`` checked for an arm (see :class:`ArmDigitalController`)."""
    if not isinstance(rule, AntiWindup):
        raise ParameterError(f"anti_windup must be an AntiWindup, got {rule!r}")
    if rule is AntiWindup.CONDITIONAL:
        raise ParameterError(
            "controller.anti_windup = 'conditional' holds one torque's estimate while its "
            "update pushes that torque past the limit; an arm's converter (15) mixes every "
            "joint's estimate into each torque (use 'applied-input')"
        )
    if rule is AntiWindup.APPLIED_INPUT and not np.any(windup):
        return AntiWindup.NONE  # no chain has an applied-input column (a link's rule too)
    if rule is AntiWindup.APPLIED_INPUT and controller.law is ArmLaw.LINEAR:
        raise ParameterError(f"{controller.name}: the applied-input rule is the converter's "
                             "(15); this controller's law is linear")  # fmt: skip
    return rule


def affine_start(controller: ArmController) -> Array:
    """``E`` with ``x(0) = E [q0 (n), θ0 (n), r0 (n × 5, row by row), 1]``, probed from the
    chains' start rules.

    Raises
    ------
    ParameterError
        If the start is not affine in the first readings and references.
    """
    n = controller.n

    def start(z: Array) -> Array:
        return np.asarray(controller.initial_state(z[:n], z[n : 2 * n],
                                                   z[2 * n :].reshape(n, 5)))  # fmt: skip

    size = 7 * n
    base = start(np.zeros(size))
    E = np.column_stack([*(start(np.eye(size)[i]) - base for i in range(size)), base])
    probe = np.random.default_rng(0).standard_normal(size)
    if not np.allclose(E @ np.append(probe, 1.0), start(probe), rtol=1e-12, atol=1e-12):
        raise ParameterError(f"{controller.name}: its start is not affine in the first "
                             "readings and references")  # fmt: skip
    return np.ascontiguousarray(E)
