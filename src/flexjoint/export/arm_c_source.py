"""C99 source of an exported arm controller: ``fj_step(c, q[N], theta[N], tau[N])``.

The step is :func:`~flexjoint.control.arm_digital_step.arm_digital_step` and its law
:func:`~flexjoint.control.arm_law_kernel.arm_torque` written in C in the same order
of operations, with the arm's model functions of
:mod:`flexjoint.model.arm_dynamics` and the Cholesky solve. No allocation, no libm
beyond ``sin``, ``cos``, ``sqrt`` and ``exp``; numbers with 17 significant digits.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..control.arm_base import (
    ACCELERATION,
    CHAIN_INPUTS,
    D1_RATE,
    GRAVITY,
    JERK,
    Q_DOT,
    THETA_DOT,
    ArmLaw,
)
from ..control.arm_digital import ArmDigitalController
from ..control.reference_form import ReferenceModel, reference_model
from ..errors import ParameterError
from .c_source import _matrix, _num, _reference_source, _vector

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ArmControllerModel:
    """The numbers of an :class:`ArmDigitalController`, as the C export writes them."""

    name: str
    n: int
    sample_time: float
    method: str
    states: tuple[str, ...]
    Phi: Array
    Gamma_s: Array
    Gamma_h: Array
    M: Array
    S: Array
    C: Array
    D: Array
    chain_states: int
    law: int
    gravity_scale: Array
    H: Array
    G: Array
    Ic: Array
    g: float
    K: Array
    I: Array  # noqa: E741 - the model's symbol
    decoupling: Array
    torque_limit: float
    measurement_bound: float
    delay: bool
    rate_step: float
    """Rate limit · Ts, N·m (``inf``: none)."""
    windup: bool
    """The applied-input anti-windup rule: the deficits are held inputs after the features."""
    start_map: Array
    start_inverse: Array
    references: tuple[ReferenceModel, ...]


def arm_controller_model(digital: ArmDigitalController) -> ArmControllerModel:
    """The numbers of ``digital``.

    Raises
    ------
    ParameterError
        For the linear and sliding laws (the baselines' have no C form here), a start
        that is not affine in the first readings and references, or a reference
        without a closed form.
    """
    c, d = digital.controller, digital.discrete
    if c.law is ArmLaw.LINEAR or c.law is ArmLaw.SLIDING:
        what = ("linear law with its inverse-dynamics feed-forward"
                if c.law is ArmLaw.LINEAR else "sliding term")
        raise ParameterError(
            f"{c.name}: the C export writes the arm's converter laws (EID); this controller's "
            f"{what} has no C form"
        )
    H, G, Ic, g, K, I = c.converter_constants()  # noqa: E741 - the model's symbol
    Dd = c.decoupling
    states = tuple(f"joint {i + 1} {label}" for i, chain in enumerate(c.chains)
                   for label in chain.linear.states)  # fmt: skip
    return ArmControllerModel(
        name=c.name, n=c.n, sample_time=d.sample_time, method=d.method.value, states=states,
        Phi=d.Phi, Gamma_s=d.Gamma_s, Gamma_h=d.Gamma_h, M=d.M, S=d.S, C=c.C, D=c.D,
        chain_states=c.chain_states, law=int(c.law),
        gravity_scale=c.kernel_parts().gravity_scale, H=H, G=G, Ic=Ic, g=float(g), K=K, I=I,
        decoupling=Dd, torque_limit=digital.torque_limit,
        measurement_bound=digital.measurement_bound, delay=digital.computation_delay,
        rate_step=float(digital.limits[1]), windup=bool(digital.limits[2]),
        start_map=digital.start_map, start_inverse=digital.start_inverse,
        references=tuple(reference_model(r) for r in digital.references),
    )  # fmt: skip


def _suffixed(text: str, i: int) -> str:
    """A joint's reference source with its names made its own (``reference_1``, …)."""
    for name in ("REFERENCE_ROWS", "BLEND_SIZE", "DURATION_POW", "BLEND0", "BLEND1", "BLEND2",
                 "BLEND3", "BLEND4", "BLEND", "reference"):  # fmt: skip
        text = re.sub(rf"\b{name}\b", f"{name}_{i}", text)
    return text


def arm_header(model: ArmControllerModel, prefix: str, guard: str) -> str:
    """The header: ``FJ_JOINTS``, the state struct, ``fj_reset`` and ``fj_step``."""
    n, ns, nh, P = model.n, model.Phi.shape[0], model.Gamma_h.shape[1], prefix.upper()
    return f"""/* Exported by flexjoint: arm controller {model.name!r}, {n} joints,
 * Ts = {model.sample_time!r} s. See README.md beside this file for the design it came from. */
#ifndef {guard}
#define {guard}

#ifdef __cplusplus
extern "C" {{
#endif

#define {P}_JOINTS {n}
#define {P}_STATES {ns}
#define {P}_SAMPLE_TIME {_num(model.sample_time)}

/* The whole controller state and its work space: fixed size, no heap. */
typedef struct {{
    double xi[{ns}];            /* discrete state of the stacked linear part */
    double held[6][{n}];         /* last good q, theta (rad); command and input deficit in
                                   flight (N m, rad/s^4); replaced q, theta readings ([4][0],
                                   [5][0]) */
    double x[{ns}];             /* continuous state at the sample; work space */
    double s[{8 * n}];             /* sampled inputs: per joint q, theta, q_d..q_d'''', g~ */
    double h[{nh}];              /* held inputs: the acting torques, the features, the
                                   deficits */
    double w[{CHAIN_INPUTS * n}];             /* the law's inputs, per joint */
    double v[{4 * n}];              /* the linear outputs, four per joint */
    double work[12][{n}];
    double mats[3][{n}][{n}];
    long k;                     /* index of the next sample: its time is k * Ts */
}} {prefix}_controller;

/* Start at sample 0 from the first encoder readings (rad, one per joint). */
void {prefix}_reset({prefix}_controller *c, const double q0[{P}_JOINTS],
              const double theta0[{P}_JOINTS]);

/* Torque commands of the next sample (N m, one per joint) from the readings q, theta
 * (rad): the built-in references at k * Ts. A reading that is NaN, infinite or beyond
 * the measurement bound is replaced by the last good one. */
void {prefix}_step({prefix}_controller *c, const double q[{P}_JOINTS],
             const double theta[{P}_JOINTS], double tau[{P}_JOINTS]);

#ifdef __cplusplus
}}
#endif

#endif
"""


_DYNAMICS = """
static void absolute_into(const double *q, double *out)
{
    double total = 0.0;
    int k;
    for (k = 0; k < N; ++k) { total += q[k]; out[k] = total; }
}

static void to_joints_inplace(double *Q)
{
    double total = 0.0;
    int k;
    for (k = N - 1; k >= 0; --k) { total += Q[k]; Q[k] = total; }
}

static void mass_matrix_into(const double *phi, double out[N][N])
{
    int k, m;
    for (k = 0; k < N; ++k) {
        for (m = 0; m < N; ++m) out[k][m] = ARM_H[k][m] * cos(phi[k] - phi[m]);
        out[k][k] += ARM_IC[k];
    }
    for (k = N - 2; k >= 0; --k) for (m = 0; m < N; ++m) out[k][m] += out[k + 1][m];
    for (m = N - 2; m >= 0; --m) for (k = 0; k < N; ++k) out[k][m] += out[k][m + 1];
    for (k = 0; k < N; ++k) for (m = 0; m < k; ++m) out[k][m] = out[m][k];
}

static void inverse_dynamics_into(const double *phi, const double *w, const double *a,
                                  double *out)
{
    int k, m;
    for (k = 0; k < N; ++k) {
        double total = ARM_IC[k] * a[k] + ARM_GRAVITY * ARM_G[k] * sin(phi[k]);
        for (m = 0; m < N; ++m) {
            double d = phi[k] - phi[m];
            total += ARM_H[k][m] * (cos(d) * a[m] + sin(d) * w[m] * w[m]);
        }
        out[k] = total;
    }
    to_joints_inplace(out);
}

static void static_rate_into(const double *phi, const double *w, const double *a, double *out)
{
    int k, m;
    for (k = 0; k < N; ++k) {
        double total = ARM_GRAVITY * ARM_G[k] * cos(phi[k]) * w[k];
        for (m = 0; m < N; ++m) total -= ARM_H[k][m] * sin(phi[k] - phi[m]) * (w[k] - w[m]) * a[m];
        out[k] = total;
    }
    to_joints_inplace(out);
}

static void jerk_terms_into(const double *phi, const double *w, const double *a,
                            const double *j, double *out)
{
    int k, m;
    for (k = 0; k < N; ++k) {
        double s = sin(phi[k]), c = cos(phi[k]);
        double total = ARM_GRAVITY * ARM_G[k] * (c * a[k] - s * w[k] * w[k]);
        for (m = 0; m < N; ++m) {
            double d = phi[k] - phi[m], d1 = w[k] - w[m], d2 = a[k] - a[m];
            double sd = sin(d), cd = cos(d);
            double c1 = -sd * d1, c2 = -cd * d1 * d1 - sd * d2;
            double s1 = cd * d1, s2 = -sd * d1 * d1 + cd * d2;
            total += ARM_H[k][m] * (c2 * a[m] + 2.0 * c1 * j[m] + s2 * w[m] * w[m]
                                    + 4.0 * s1 * w[m] * a[m]
                                    + sd * (2.0 * a[m] * a[m] + 2.0 * w[m] * j[m]));
        }
        out[k] = total;
    }
    to_joints_inplace(out);
}

/* out = M^-1 b for the symmetric positive definite M; L is work space */
static void cholesky_solve(double M[N][N], const double *b, double L[N][N], double *out)
{
    int i, j, k;
    for (i = 0; i < N; ++i) {
        for (j = 0; j <= i; ++j) {
            double s = M[i][j];
            for (k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
            if (i == j) L[i][i] = s > 0.0 ? sqrt(s) : NAN;
            else L[i][j] = s / L[j][j];
        }
    }
    for (i = 0; i < N; ++i) {
        double s = b[i];
        for (k = 0; k < i; ++k) s -= L[i][k] * out[k];
        out[i] = s / L[i][i];
    }
    for (i = N - 1; i >= 0; --i) {
        double s = out[i];
        for (k = i + 1; k < N; ++k) s -= L[k][i] * out[k];
        out[i] = s / L[i][i];
    }
}
"""


def _law(prefix: str) -> str:
    """The converter laws (1: tracker, 2: Kalman derivatives), as ``arm_torque``."""
    return f"""
/* a = M^-1 (K (theta - q) - g(q)) and its rate j along the velocity estimates */
static void link_features_into({prefix}_controller *c, const double *q, const double *theta)
{{
    double (*work)[N] = c->work;
    int i;
    absolute_into(q, work[W_PHI]);
    mass_matrix_into(work[W_PHI], c->mats[0]);
    inverse_dynamics_into(work[W_PHI], work[W_ZERO], work[W_ZERO], work[W_SCRATCH]);
    for (i = 0; i < N; ++i) work[W_RHS][i] = ARM_K[i] * (theta[i] - q[i]) - work[W_SCRATCH][i];
    cholesky_solve(c->mats[0], work[W_RHS], c->mats[2], work[W_ACC]);
    for (i = 0; i < N; ++i) {{
        c->w[INPUTS * i + IN_ACCELERATION] = work[W_ACC][i];
        work[W_SCRATCH][i] = c->x[CHAIN_STATES * i + Q_DOT];
    }}
    absolute_into(work[W_SCRATCH], work[W_W]);
    absolute_into(work[W_ACC], work[W_JERK]);
    static_rate_into(work[W_PHI], work[W_W], work[W_JERK], work[W_REST]);
    for (i = 0; i < N; ++i)
        work[W_RHS][i] = ARM_K[i] * (c->x[CHAIN_STATES * i + THETA_DOT]
                                     - c->x[CHAIN_STATES * i + Q_DOT]) - work[W_REST][i];
    cholesky_solve(c->mats[0], work[W_RHS], c->mats[2], work[W_QDD]);
    for (i = 0; i < N; ++i) c->w[INPUTS * i + IN_JERK] = work[W_QDD][i];
}}

/* the limited torques of the law into work[W_TAU], with w filled (arm_torque) */
static void arm_torque({prefix}_controller *c, const double *q, const double *theta,
                       const double r[N][5])
{{
    double (*work)[N] = c->work;
    double (*M)[N] = c->mats[0];
    int i, m, d, col;
    for (i = 0; i < N; ++i) {{
        c->w[INPUTS * i] = q[i];
        c->w[INPUTS * i + 1] = theta[i];
        c->w[INPUTS * i + 2] = 0.0;
        for (d = 0; d < 5; ++d) c->w[INPUTS * i + 3 + d] = r[i][d];
    }}
    if (HAS_GRAVITY) {{
        absolute_into(q, work[W_PHI]);
        inverse_dynamics_into(work[W_PHI], work[W_ZERO], work[W_ZERO], work[W_SCRATCH]);
        for (i = 0; i < N; ++i)
            c->w[INPUTS * i + IN_GRAVITY] = work[W_SCRATCH][i] * GRAVITY_SCALE[i];
    }}
    if (LAW == 2) link_features_into(c, q, theta);
    for (i = 0; i < 4 * N; ++i) {{
        double total = 0.0;
        for (col = 0; col < N_STATES; ++col) total += C_OUT[i][col] * c->x[col];
        for (col = 0; col < INPUTS * N; ++col) total += D_OUT[i][col] * c->w[col];
        c->v[i] = total;
    }}
    for (i = 0; i < N; ++i) {{
        work[W_SCRATCH][i] = c->v[4 * i + 1];
        work[W_REST][i] = c->v[4 * i + 2];
        if (LAW == 2)
            work[W_RHS][i] = c->w[INPUTS * i + IN_JERK]
                + c->x[CHAIN_STATES * i + D1_RATE] * ARM_D[i] / ARM_K[i];
        else
            work[W_RHS][i] = c->x[CHAIN_STATES * i + 3];
    }}
    absolute_into(q, work[W_PHI]);
    absolute_into(work[W_SCRATCH], work[W_W]);
    absolute_into(work[W_REST], work[W_ACC]);
    absolute_into(work[W_RHS], work[W_JERK]);
    if (LAW != 2) mass_matrix_into(work[W_PHI], M);
    jerk_terms_into(work[W_PHI], work[W_W], work[W_ACC], work[W_JERK], work[W_XI]);
    for (i = 0; i < N; ++i) work[W_REST][i] = c->v[4 * i + 2] - r[i][2];
    for (i = 0; i < N; ++i) {{
        double total = work[W_XI][i] + ARM_K[i] * (r[i][2] + work[W_REST][i]);
        double tau;
        for (m = 0; m < N; ++m)
            total += M[i][m] * (c->v[4 * m] + r[m][4] - ARM_D[m] * work[W_REST][m]);
        tau = ARM_I[i] * total / ARM_K[i] - ARM_K[i] * (q[i] - theta[i]);
        work[W_BIAS][i] = tau;  /* the demand, for the rate limit and the deficit */
        tau = (-TORQUE_LIMIT > tau) ? -TORQUE_LIMIT : tau;  /* Python's max, then min */
        tau = (TORQUE_LIMIT < tau) ? TORQUE_LIMIT : tau;
        work[W_TAU][i] = tau;
        c->w[INPUTS * i + 2] = tau;
    }}
}}
"""


def arm_source(model: ArmControllerModel, prefix: str, header_name: str) -> str:
    """The translation unit implementing :func:`arm_header`'s entry points."""
    n, ns = model.n, model.Phi.shape[0]
    joints = tuple(f"joint {i + 1}" for i in range(n))
    s_labels = tuple(f"{j} {x}" for j in joints for x in
                     ("q", "theta", "q_d", "q_d'", "q_d''", "q_d'''", "q_d''''", "g~"))  # fmt: skip
    h_labels = (*(f"{j} tau" for j in joints), *(f"{j} a" for j in joints),
                *(f"{j} j" for j in joints))[: model.Gamma_h.shape[1]]  # fmt: skip
    w_labels = tuple(f"{j} w{k}" for j in joints for k in range(CHAIN_INPUTS))
    v_labels = tuple(f"{j} v{k}" for j in joints for k in range(4))
    start_cols = (*(f"{j} q0" for j in joints), *(f"{j} theta0" for j in joints),
                  *(f"{j} r0[{d}]" for j in joints for d in range(5)), "1")  # fmt: skip
    arrays = "".join([
        _matrix("PHI", model.Phi, model.states, model.states),
        _matrix("GAMMA_S", model.Gamma_s, model.states, s_labels),
        _matrix("GAMMA_H", model.Gamma_h, model.states, h_labels),
        _matrix("STATE_M", model.M, model.states, model.states),
        _matrix("STATE_S", model.S, model.states, s_labels),
        _matrix("C_OUT", model.C, v_labels, model.states),
        _matrix("D_OUT", model.D, v_labels, w_labels),
        _matrix("START_MAP", model.start_map, model.states, start_cols),
        _matrix("START_INVERSE", model.start_inverse, model.states, model.states),
        _matrix("ARM_H", model.H, joints, joints),
        _vector("ARM_G", model.G, joints), _vector("ARM_IC", model.Ic, joints),
        _vector("ARM_K", model.K, joints), _vector("ARM_I", model.I, joints),
        _vector("ARM_D", model.decoupling, joints),
        _vector("GRAVITY_SCALE", model.gravity_scale, joints),
    ])  # fmt: skip
    references = "".join(_suffixed(_reference_source(r), i) for i, r in
                         enumerate(model.references))  # fmt: skip
    table = "\n".join(f"    reference_{i}(t, r[{i}]);" for i in range(n))
    return f"""/* Exported by flexjoint: arm controller {model.name!r},
 * discretised by {model.method} at Ts = {model.sample_time!r} s.
 * C99, no allocation, libm: sin, cos, sqrt, exp. */
#include "{header_name}"

#include <math.h>

#define N {n}
#define N_STATES {ns}
#define N_HELD {model.Gamma_h.shape[1]}
#define INPUTS {CHAIN_INPUTS}
#define CHAIN_STATES {model.chain_states}
#define LAW {model.law}
#define HAS_GRAVITY {int(np.any(model.gravity_scale != 0.0))}
#define ARM_GRAVITY {_num(model.g)}
#define SAMPLE_TIME {_num(model.sample_time)}
#define TORQUE_LIMIT {_num(model.torque_limit)}
#define MEASUREMENT_BOUND {_num(model.measurement_bound)}
#define DELAY {1 if model.delay else 0}
#define RATE_STEP {_num(model.rate_step)}
#define HAS_RATE_LIMIT {int(np.isfinite(model.rate_step))}
#define WINDUP {int(model.windup)}
#define IN_GRAVITY {GRAVITY}
#define IN_ACCELERATION {ACCELERATION}
#define IN_JERK {JERK}
#define Q_DOT {Q_DOT}
#define THETA_DOT {THETA_DOT}
#define D1_RATE {D1_RATE}
enum {{ W_PHI, W_W, W_ACC, W_JERK, W_XI, W_REST, W_TAU, W_BIAS, W_ZERO, W_RHS, W_QDD,
       W_SCRATCH }};

{arrays}
{references}
static void references(double t, double r[N][5])
{{
{table}
}}
{_DYNAMICS}{_law(prefix)}
/* the sampled inputs s and the continuous state x = M xi + S s at readings q, theta */
static void sample({prefix}_controller *c, const double *q, const double *theta,
                   const double r[N][5])
{{
    double (*work)[N] = c->work;
    int i, d, row, col;
    if (HAS_GRAVITY) {{
        absolute_into(q, work[W_PHI]);
        inverse_dynamics_into(work[W_PHI], work[W_ZERO], work[W_ZERO], work[W_SCRATCH]);
    }}
    for (i = 0; i < N; ++i) {{
        c->s[8 * i] = q[i];
        c->s[8 * i + 1] = theta[i];
        for (d = 0; d < 5; ++d) c->s[8 * i + 2 + d] = r[i][d];
        c->s[8 * i + 7] = HAS_GRAVITY ? work[W_SCRATCH][i] * GRAVITY_SCALE[i] : 0.0;
    }}
    for (row = 0; row < N_STATES; ++row) {{
        double total = 0.0;
        for (col = 0; col < N_STATES; ++col) total += STATE_M[row][col] * c->xi[col];
        for (col = 0; col < 8 * N; ++col) total += STATE_S[row][col] * c->s[col];
        c->x[row] = total;
    }}
}}

void {prefix}_reset({prefix}_controller *c, const double q0[N], const double theta0[N])
{{
    double r[N][5], z[7 * N + 1];
    int i, d, row, col;
    for (row = 0; row < 12; ++row) for (i = 0; i < N; ++i) c->work[row][i] = 0.0;
    for (i = 0; i < INPUTS * N; ++i) c->w[i] = 0.0;
    references(0.0, r);
    for (i = 0; i < N; ++i) {{
        z[i] = isfinite(q0[i]) ? q0[i] : 0.0;
        z[N + i] = isfinite(theta0[i]) ? theta0[i] : 0.0;
        for (d = 0; d < 5; ++d) z[2 * N + 5 * i + d] = r[i][d];
        c->held[0][i] = z[i];
        c->held[1][i] = z[N + i];
        for (d = 2; d < 6; ++d) c->held[d][i] = 0.0;
    }}
    z[7 * N] = 1.0;
    for (row = 0; row < N_STATES; ++row) {{
        double total = 0.0;
        for (col = 0; col < 7 * N + 1; ++col) total += START_MAP[row][col] * z[col];
        c->xi[row] = total;  /* x(0), made the discrete state below */
    }}
    for (i = 0; i < N; ++i) c->x[i] = 0.0;
    sample(c, z, z + N, (const double (*)[5])r);
    for (row = 0; row < N_STATES; ++row) {{
        double total = 0.0;
        for (col = 0; col < 8 * N; ++col) total += STATE_S[row][col] * c->s[col];
        c->x[row] = c->xi[row] - total;
    }}
    for (row = 0; row < N_STATES; ++row) {{
        double total = 0.0;
        for (col = 0; col < N_STATES; ++col) total += START_INVERSE[row][col] * c->x[col];
        c->xi[row] = total;
    }}
    c->k = 0;
}}

void {prefix}_step({prefix}_controller *c, const double q[N], const double theta[N],
             double tau[N])
{{
    double r[N][5];
    int i, row, col;
    for (i = 0; i < N; ++i) {{
        if (fabs(q[i]) <= MEASUREMENT_BOUND) c->held[0][i] = q[i];
        else c->held[4][0] += 1.0;
        if (fabs(theta[i]) <= MEASUREMENT_BOUND) c->held[1][i] = theta[i];
        else c->held[5][0] += 1.0;
    }}
    references((double)c->k * SAMPLE_TIME, r);
    sample(c, c->held[0], c->held[1], (const double (*)[5])r);
    arm_torque(c, c->held[0], c->held[1], (const double (*)[5])r);
    if (HAS_RATE_LIMIT)  /* the rate first, then the magnitude */
        for (i = 0; i < N; ++i) {{
            double last = c->held[2][i], command = c->work[W_BIAS][i];
            command = (last - RATE_STEP > command) ? last - RATE_STEP : command;
            command = (last + RATE_STEP < command) ? last + RATE_STEP : command;
            command = (-TORQUE_LIMIT > command) ? -TORQUE_LIMIT : command;
            c->work[W_TAU][i] = (TORQUE_LIMIT < command) ? TORQUE_LIMIT : command;
        }}
    if (WINDUP) {{  /* the converter's input deficit (diag(I/K) M(q))^-1 (demand - tau) */
        for (i = 0; i < N; ++i)
            c->work[W_RHS][i] = ARM_K[i] / ARM_I[i] * (c->work[W_BIAS][i] - c->work[W_TAU][i]);
        cholesky_solve(c->mats[0], c->work[W_RHS], c->mats[2], c->work[W_QDD]);
    }}
    for (i = 0; i < N; ++i) {{
        tau[i] = DELAY ? c->held[2][i] : c->work[W_TAU][i];
        c->h[i] = tau[i];
        c->held[2][i] = c->work[W_TAU][i];
    }}
    if (LAW == 2)
        for (i = 0; i < N; ++i) {{
            c->h[N + i] = c->w[INPUTS * i + IN_ACCELERATION];
            c->h[2 * N + i] = c->w[INPUTS * i + IN_JERK];
        }}
    if (WINDUP)
        for (i = 0; i < N; ++i) {{
            c->h[N_HELD - N + i] = DELAY ? c->held[3][i] : c->work[W_QDD][i];
            c->held[3][i] = c->work[W_QDD][i];
        }}
    for (row = 0; row < N_STATES; ++row) {{
        double total = 0.0;
        for (col = 0; col < N_STATES; ++col) total += PHI[row][col] * c->xi[col];
        for (col = 0; col < 8 * N; ++col) total += GAMMA_S[row][col] * c->s[col];
        for (col = 0; col < N_HELD; ++col) total += GAMMA_H[row][col] * c->h[col];
        c->x[row] = total;
    }}
    for (row = 0; row < N_STATES; ++row) c->xi[row] = c->x[row];
    c->k += 1;
}}
"""
