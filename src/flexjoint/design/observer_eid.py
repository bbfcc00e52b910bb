"""EID with a model-based estimator: ``[controller] estimator = "observer"``.

The paper's chain gets e2..e4 by differentiating the measured angle three
times (the tracker (13)) and the equivalent input disturbance δ from an
observer of the error system (19), (32). Here both come from one Kalman
filter on the nominal plant (:mod:`~flexjoint.design.kalman`) that reads q
and θ and the applied torque: it estimates the velocities and the lumped
disturbances d1 (link) and d2 (motor), which stand for everything the
nominal model leaves out, like d of (16). As in (33)-(35) the estimates are
filtered by F(s) (40) and cancelled where they act: a constant d1 is held
off by the motor-angle offset −d1/K and the torque −d1, d2 by the torque −d2.
So the torque the estimate cancels, ``d̃ = d̃1 + d̃2``, is the equivalent input
disturbance of this structure (in N·m, at the motor).

The feedback is the LQR (41)-(44) with the paper's weights ``Q2``, ``R2`` on
the flat-output chain ``ζ = [q, q̇, q̈, q⁽³⁾] − reference`` of the plant
linearised at the angle ``q_lin`` (gravity stiffness ``mgL cos q_lin``), fed
by the estimates:

    τ = τ_d(r) − d̃1 − d̃2 + (IJ/K) K_f T (x̂ − x_eq),
    x_eq = [q_d, θ_d − d̃1/K, q̇_d, θ̇_d − ḋ̃1/K],

with ``θ_d``, ``τ_d`` the nominal model's inverse dynamics along q_d and
``T`` the map from ``[q, θ, q̇, θ̇]`` to ζ. Everything is linear in the
controller state, so the controller is a linear part with the linear torque
law, and every engine runs it from one definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np
import scipy.signal
from numpy.typing import NDArray

from .._html import html_table, poles_text, verdict
from .._validation import finite
from ..errors import DesignError, ParameterError
from ..model.params import PlantParameters
from .certificate import pole_pairs
from .filters import LowPassFilter
from .gains import FeedbackWeights
from .kalman import OBSERVER_STATES, KalmanWeights, ObserverModel, filter_part, kalman_gain
from .sampled_loop import LinearController, continuous_loop, sampled_loop

Array = NDArray[np.float64]

CONTROLLER_INPUTS = ("q", "theta", "sin_q", "tau")
"""The measured and held inputs of the linear part, before the reference."""
CONTROLLER_OUTPUTS = ("tau", "d_tilde", "q_dot_hat", "theta_dot_hat")


@dataclass(frozen=True)
class ObserverEIDSettings:
    """Design choices of EID with the Kalman estimator (module docstring).

    Parameters
    ----------
    kalman : KalmanWeights
        Noise intensities of the estimator.
    feedback : FeedbackWeights
        ``Q2``, ``R2`` of (42) on the flat-output chain.
    lowpass : LowPassFilter
        F(s) of (33) applied to d̂1 and d̂2; (40) is first order.
    linearization_angle : float, optional
        ``q_lin``, rad: where the plant is linearised for the LQR and the
        certificate. ``None``: where ``cos q_d`` takes its mean over the first
        20 s of the reference (``flexjoint.scenario.LINEARIZATION_HORIZON``).
    """

    type: ClassVar[str] = "eid"
    estimator: ClassVar[str] = "observer"
    kalman: KalmanWeights
    feedback: FeedbackWeights
    lowpass: LowPassFilter
    linearization_angle: float | None = None

    def __post_init__(self) -> None:
        for name, kind in (
            ("kalman", KalmanWeights),
            ("feedback", FeedbackWeights),
            ("lowpass", LowPassFilter),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(
                    f"controller.{name} must be a {kind.__name__}, got {getattr(self, name)!r}"
                )
        if self.linearization_angle is not None:
            angle = finite("controller.linearization_angle", self.linearization_angle)
            object.__setattr__(self, "linearization_angle", angle)


def chain_system(p: PlantParameters, gravity_stiffness: float) -> tuple[Array, Array, Array]:
    """``(A_ζ, B_ζ, T)`` of the plant linearised with stiffness ``mgL cos q_lin``.

    ``ζ = T [q, θ, q̇, θ̇]`` is ``[q, q̇, q̈, q⁽³⁾]``; ``ζ̇ = A_ζ ζ + B_ζ u`` with
    ``u = K τ/(IJ)`` (rad/s⁴, the unit of u_e in (12)).
    """
    k, g = p.K, gravity_stiffness
    T = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [-(k + g) / p.J, k / p.J, 0.0, 0.0],
            [0.0, 0.0, -(k + g) / p.J, k / p.J],
        ]
    )
    A = np.zeros((4, 4))
    A[0, 1] = A[1, 2] = A[2, 3] = 1.0
    A[3, 0] = -g * k / (p.I * p.J)
    A[3, 2] = -((k + g) / p.J + k / p.I)
    B = np.array([[0.0], [0.0], [0.0], [1.0]])
    return A, B, T


def linearized_plant(p: PlantParameters, angle: float) -> tuple[Array, Array]:
    """``(A_p, b_p)`` of (4)-(5) on ``[q, θ, q̇, θ̇]`` linearised at ``q = angle``."""
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 0] = -(p.K + p.mgL * math.cos(angle)) / p.J
    A[2, 1] = p.K / p.J
    A[3, 0] = p.K / p.I
    A[3, 1] = -p.K / p.I
    return A, np.array([0.0, 0.0, 0.0, 1.0 / p.I])


@dataclass(frozen=True, eq=False)
class ObserverEIDDesign:
    """Gains and linear part of EID with the Kalman estimator.

    Attributes
    ----------
    nominal : PlantParameters
    settings : ObserverEIDSettings
    noise_sample_time : float
        Ts of the reading noise the Kalman gain is designed for, s.
    linearization_angle : float
        ``q_lin``, rad.
    model : ObserverModel
    L : ndarray, shape (7, 2)
        Kalman gain.
    Kf : ndarray, shape (1, 4)
        LQR gain on the chain ζ (rad/s⁴ per unit of ζ), as (44).
    k_state : ndarray, shape (4,)
        ``(IJ/K) K_f T``: torque per unit of ``x̂ − x_eq``, N·m/rad and N·m·s/rad.
    """

    nominal: PlantParameters
    settings: ObserverEIDSettings
    noise_sample_time: float
    linearization_angle: float
    model: ObserverModel = field(repr=False)
    L: Array = field(repr=False)
    Kf: Array = field(repr=False)
    k_state: Array = field(repr=False)

    def _repr_html_(self) -> str:
        """Settings and gains as a table, for notebooks (the certificate is the
        scenario's: it checks the loop at the scenario's sample time)."""
        s = self.settings
        omega = s.feedback.bandwidth
        bandwidth = "none (Q2 = q2·I)" if omega is None else f"{omega:g} rad/s"
        rows = [
            ("feedback q2 of (42)", f"{s.feedback.q2:g}"),
            ("feedback bandwidth ω", bandwidth),
            ("filter T of (40)", f"{s.lowpass.time_constant:g} s"),
            ("K_f of (41)", ", ".join(f"{k:.5g}" for k in np.ravel(self.Kf))),
            ("Kalman gain L", f"{self.L.shape[0]} × {self.L.shape[1]}"),
        ]
        return html_table("Kalman-estimator EID design", rows)

    @classmethod
    def from_settings(
        cls,
        nominal: PlantParameters,
        settings: ObserverEIDSettings,
        noise_sample_time: float,
        linearization_angle: float,
    ) -> ObserverEIDDesign:
        """Kalman gain and LQR for ``settings`` on the ``nominal`` model.

        Raises
        ------
        DesignError
            If a Riccati equation has no stabilising solution.
        """
        from .gains import _care

        model = ObserverModel.from_nominal(nominal)
        L = kalman_gain(model, settings.kalman, noise_sample_time)
        stiffness = nominal.mgL * math.cos(linearization_angle)
        A, B, T = chain_system(nominal, stiffness)
        R2 = np.array([[settings.feedback.r2]])
        S2 = _care(A, B, settings.feedback.state_weight(), R2, "feedback (43)")
        Kf = np.asarray(-np.linalg.solve(R2, B.T @ S2), dtype=float)
        k_state = nominal.I * nominal.J / nominal.K * (Kf @ T)[0]
        if not np.all(np.isfinite(k_state)):
            raise DesignError("the feedback gain of [controller.feedback] is not finite")
        return cls(nominal, settings, noise_sample_time, linearization_angle, model, L, Kf, k_state)

    @cached_property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """eig(A_o − L C_o), 1/s: the estimation error's dynamics."""
        return np.asarray(np.linalg.eigvals(self.model.A - self.L @ self.model.C), dtype=complex)

    @cached_property
    def feedback_poles(self) -> NDArray[np.complex128]:
        """eig(A_ζ + B_ζ K_f), 1/s, at the linearisation angle."""
        stiffness = self.nominal.mgL * math.cos(self.linearization_angle)
        A, B, _ = chain_system(self.nominal, stiffness)
        return np.asarray(np.linalg.eigvals(A + B @ self.Kf), dtype=complex)

    @cached_property
    def linear_controller(self) -> LinearController:
        """The linear part as the loop check reads it (torque output, no reference)."""
        A, B, C, _ = self.linear_part
        return LinearController(A=A, B_y=B[:, :3], b_tau=B[:, 3], c=C[0], d_y=np.zeros(3))

    @cached_property
    def filter_realization(self) -> tuple[Array, Array, Array]:
        """``(A_f, b_f, c_f)`` of F(s) for one channel (F strictly proper)."""
        num, den = self.settings.lowpass.transfer_function()
        A, B, C, D = scipy.signal.tf2ss(num, den)
        if np.any(D != 0.0):
            raise AssertionError("F(s) must be strictly proper")
        return np.asarray(A, float), np.asarray(B, float)[:, 0], np.asarray(C, float)[0]

    @cached_property
    def linear_part(self) -> tuple[Array, Array, Array, tuple[str, ...]]:
        """``(A_c, B_c, C_c, states)`` on the inputs :data:`CONTROLLER_INPUTS`.

        States: the 7 estimates, then F(s) of d̂1, of d̂2 and of the rate ḋ̂1.
        Outputs :data:`CONTROLLER_OUTPUTS` without their reference part.
        """
        Af, bf, cf = self.filter_realization
        nf = Af.shape[0]
        n = 7 + 3 * nf
        m = self.model
        A = np.zeros((n, n))
        B = np.zeros((n, len(CONTROLLER_INPUTS)))
        A[:7, :7], B[:7, :4] = filter_part(m, self.L)
        f1, f2, f3 = (slice(7 + i * nf, 7 + (i + 1) * nf) for i in range(3))
        for channel, source in ((f1, 4), (f2, 6), (f3, 5)):  # d1, d2, ḋ1
            A[channel, channel] = Af
            A[channel, source] = bf
        C = np.zeros((len(CONTROLLER_OUTPUTS), n))
        k = self.k_state
        K = self.nominal.K
        C[0, :4] = k
        C[0, f1] = cf * (k[1] / K - 1.0)
        C[0, f2] = -cf
        C[0, f3] = cf * k[3] / K
        C[1, f1] = C[1, f2] = cf
        C[2, 2] = 1.0
        C[3, 3] = 1.0
        states = (
            *OBSERVER_STATES,
            *(f"d1_filter{i + 1}" for i in range(nf)),
            *(f"d2_filter{i + 1}" for i in range(nf)),
            *(f"d1_rate_filter{i + 1}" for i in range(nf)),
        )
        return A, B, C, states


@dataclass(frozen=True)
class LoopCheck:
    """Where the certificate checks the loop.

    Parameters
    ----------
    sample_time : float or None
        Ts of the digital loop, s; ``None`` checks the continuous loop.
    computation_delay : bool
        The command acts one sample late.
    angles : tuple of float
        Linearisation angles, rad: the set-point, or samples along the reference.
    """

    sample_time: float | None
    computation_delay: bool
    angles: tuple[float, ...]


@dataclass(frozen=True, eq=False)
class ObserverCertificate:
    """What is proven about the Kalman-estimator EID loop, checked numerically.

    On the nominal model the estimation error obeys ``ẋ̃ = (A_o − L C) x̃``
    whatever the control (the estimator sees the applied torque and the
    gravity of the measured angle), so the estimate does not feed back into
    itself: the loop of (45) is absent and its small-gain condition holds
    trivially. Local exponential stability at an angle then needs the
    linearised closed loop, which is checked as it runs: sampled (zero-order
    hold, the torque held, optionally one sample late) with spectral radius
    < 1, or continuous with all eigenvalues in the open left half-plane, at
    each angle of :class:`LoopCheck` (a frozen-angle check along a moving
    reference: necessary, not sufficient, for the time-varying loop).

    Attributes
    ----------
    estimator_poles, feedback_poles : ndarray of complex
        1/s.
    loop_margin : float
        The largest spectral radius (sampled) or the largest real part, 1/s
        (continuous), over the angles.
    worst_angle : float
        The angle where ``loop_margin`` is attained, rad.
    sampled : bool
    noise_gain : float
        RMS torque per encoder LSB when each reading errs uniformly within
        ±LSB/2 (σ = LSB/√12), N·m/rad, at the first angle.
    """

    estimator_poles: NDArray[np.complex128]
    feedback_poles: NDArray[np.complex128]
    loop_margin: float
    worst_angle: float
    sampled: bool
    noise_gain: float

    @property
    def loop_stable(self) -> bool:
        """The linearised loop is stable at every checked angle."""
        return self.loop_margin < 1.0 if self.sampled else self.loop_margin < 0.0

    @property
    def certified(self) -> bool:
        """Estimator and feedback Hurwitz, and the linearised loop stable."""
        return bool(
            np.all(self.estimator_poles.real < 0.0)
            and np.all(self.feedback_poles.real < 0.0)
            and self.loop_stable
        )

    def as_dict(self) -> dict[str, object]:
        """JSON-ready mapping; poles as ``[re, im]`` pairs sorted by real part."""
        return {
            "estimator_poles": pole_pairs(self.estimator_poles),
            "feedback_poles": pole_pairs(self.feedback_poles),
            "loop_sampled": self.sampled,
            "loop_margin": self.loop_margin,
            "loop_worst_angle": self.worst_angle,
            "loop_stable": self.loop_stable,
            "noise_gain": self.noise_gain,
            "certified": self.certified,
        }

    def _repr_html_(self) -> str:
        """The certificate as a table, for notebooks."""
        what = "spectral radius" if self.sampled else "largest real part, 1/s"
        rows = [
            ("estimator poles", poles_text(self.estimator_poles)),
            ("feedback poles", poles_text(self.feedback_poles)),
            (f"linearised loop: {what}",
             f"{self.loop_margin:.6f} (worst at q = {self.worst_angle:.4f} rad)"),
            ("noise gain", f"{self.noise_gain:.4g} N·m RMS per rad of encoder LSB"),
            ("verdict", verdict(self.certified)),
        ]  # fmt: skip
        return html_table("Kalman-estimator EID certificate", rows)

    def failures(self) -> list[str]:
        """Human-readable reasons the certificate fails (empty if certified)."""
        out = []
        if not np.all(self.estimator_poles.real < 0.0):
            out.append("the Kalman estimator is not stable")
        if not np.all(self.feedback_poles.real < 0.0):
            out.append("A_zeta + B_zeta K_f is not Hurwitz")
        if not self.loop_stable:
            what = "spectral radius" if self.sampled else "largest real part"
            bound = "< 1" if self.sampled else "< 0"
            out.append(
                f"the linearised {'sampled' if self.sampled else 'continuous'} loop is unstable "
                f"at q = {self.worst_angle:.4g} rad ({what} {self.loop_margin:.6g}, needs {bound})"
            )
        return out


def observer_certificate(design: ObserverEIDDesign, check: LoopCheck) -> ObserverCertificate:
    """Evaluate :class:`ObserverCertificate` for ``design`` at ``check``."""

    ctrl = design.linear_controller
    margins = []
    for angle in check.angles:
        plant = linearized_plant(design.nominal, angle)
        if check.sample_time is None:
            A = continuous_loop(plant, ctrl, angle)
            margins.append(float(np.max(np.linalg.eigvals(A).real)))
        else:
            loop = sampled_loop(plant, ctrl, angle, check.sample_time, check.computation_delay)
            margins.append(loop.spectral_radius)
    worst = int(np.argmax(margins))
    Ts = check.sample_time if check.sample_time is not None else design.noise_sample_time
    first = check.angles[0]
    noise_loop = sampled_loop(
        linearized_plant(design.nominal, first), ctrl, first, Ts, check.computation_delay
    )
    return ObserverCertificate(
        estimator_poles=design.estimator_poles,
        feedback_poles=design.feedback_poles,
        loop_margin=margins[worst],
        worst_angle=float(check.angles[worst]),
        sampled=check.sample_time is not None,
        noise_gain=noise_loop.torque_rms(1.0 / math.sqrt(12.0)),
    )
