"""C99 source of an exported controller: a header and one translation unit.

The step is :func:`~flexjoint.control.digital_step.digital_step` written in C
in the same order of operations: the reading guard, the outputs ``v``, the
torque law, the limiter, the state update with the torque that acts, and the
conditional-integration rule. No allocation, no libm beyond ``sin``, ``cos``
and ``exp``; every matrix is a ``static const`` array with its row and column
labels in comments. Numbers are written with 17 significant digits, which
round-trip IEEE doubles exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .model import ControllerModel, ReferenceModel

Array = NDArray[np.float64]


def _num(x: float) -> str:
    if np.isposinf(x):
        return "HUGE_VAL"
    if np.isneginf(x):
        return "(-HUGE_VAL)"
    text = repr(float(x))
    return text if ("." in text or "e" in text) else text + ".0"


def _vector(name: str, values: Array, labels: tuple[str, ...] | None = None) -> str:
    values = np.atleast_1d(np.asarray(values, dtype=float))
    if values.size == 0:
        return f"static const double {name}[1] = {{0.0}}; /* empty */\n"
    items = []
    for i, v in enumerate(values):
        note = f" /* {labels[i]} */" if labels is not None else ""
        items.append(f"    {_num(v)},{note}")
    return f"static const double {name}[{values.size}] = {{\n" + "\n".join(items) + "\n};\n"


def _matrix(
    name: str, values: Array, row_labels: tuple[str, ...], col_labels: tuple[str, ...]
) -> str:
    values = np.asarray(values, dtype=float)
    rows, cols = values.shape
    if rows == 0 or cols == 0:
        return f"static const double {name}[1][1] = {{{{0.0}}}}; /* empty */\n"
    lines = [f"/* columns: {', '.join(col_labels)} */"]
    lines.append(f"static const double {name}[{rows}][{cols}] = {{")
    for r in range(rows):
        cells = ", ".join(_num(v) for v in values[r])
        lines.append(f"    {{{cells}}}, /* {row_labels[r]} */")
    lines.append("};")
    return "\n".join(lines) + "\n"


def header(model: ControllerModel, prefix: str, guard: str) -> str:
    """The header: the state struct and the entry points (reset, step, set_target and
    step_reference)."""
    n = max(model.n, 1)
    return f"""/* Exported by flexjoint: controller {model.name!r}, Ts = {model.sample_time!r} s.
 * See README.md beside this file for the design it came from. */
#ifndef {guard}
#define {guard}

#ifdef __cplusplus
extern "C" {{
#endif

#define {prefix.upper()}_STATES {model.n}
#define {prefix.upper()}_SAMPLE_TIME {_num(model.sample_time)}

/* The whole controller state: fixed size, no heap. */
typedef struct {{
    double xi[{n}];          /* discrete state of the linear part */
    double scratch[{n}];     /* work space of one update */
    double held_q;           /* last good reading of q, rad */
    double held_theta;       /* last good reading of theta, rad */
    double last_command;     /* torque command of the last sample, N m */
    double last_deficit;     /* demanded minus commanded torque, last sample, N m */
    double outputs[4];       /* linear outputs v of the last sample */
    double bad_q, bad_theta; /* readings replaced by the last good one */
    double limited;          /* samples whose command was limited */
    double faults;           /* samples whose demand was not finite */
    long k;                  /* index of the next sample: its time is k * Ts */
    double target;           /* set-point of {prefix}_set_target, rad */
    int has_target;          /* 1 once {prefix}_set_target replaced the built-in reference */
}} {prefix}_controller;

/* Start at sample 0 from the first encoder readings q0, theta0 (rad), with the
 * built-in reference of the scenario. */
void {prefix}_reset({prefix}_controller *c, double q0, double theta0);

/* Torque command of the next sample from the readings q, theta (rad), N m: the
 * built-in reference at k * Ts, or the set-point of {prefix}_set_target. */
double {prefix}_step({prefix}_controller *c, double q, double theta);

/* A new set-point q_target (rad) from the next sample on: {prefix}_step then reads
 * the reference [q_target, 0, 0, 0, 0]. Returns 0, or -1 (nothing changed) for a
 * target that is not finite or lies beyond the measurement bound. */
int {prefix}_set_target({prefix}_controller *c, double q_target);

/* Torque command of the next sample with the caller's reference r = [q_d, q_d',
 * q_d'', q_d''', q_d''''] (rad, rad/s, ..., rad/s^4), e.g. from a motion planner.
 * An r with an entry that is not finite is not used: the sample reads the reference
 * of {prefix}_step and counts a fault. */
double {prefix}_step_reference({prefix}_controller *c, double q, double theta,
                               const double r[5]);

#ifdef __cplusplus
}}
#endif

#endif
"""


def _reference_source(ref: ReferenceModel) -> str:
    """``static void reference(double t, double r[5])`` for ``ref``."""
    if ref.kind == "setpoint":
        return f"""static void reference(double t, double r[5])
{{
    (void)t;
    r[0] = {_num(ref.values["value"])};
    r[1] = 0.0;
    r[2] = 0.0;
    r[3] = 0.0;
    r[4] = 0.0;
}}
"""
    if ref.kind == "rest-to-rest":
        v = ref.values
        tables = "".join(_vector(f"BLEND{k}", ref.tables[f"blend{k}"]) for k in range(5)) + _vector(
            "DURATION_POW", ref.tables["duration_powers"]
        )
        lengths = ", ".join(str(ref.tables[f"blend{k}"].size) for k in range(5))
        names = "BLEND0, BLEND1, BLEND2, BLEND3, BLEND4"
        return f"""{tables}static const double *const BLEND[5] = {{{names}}};
static const int BLEND_SIZE[5] = {{{lengths}}};

/* 9th-order rest-to-rest move: the blend polynomial by Horner's rule. */
static void reference(double t, double r[5])
{{
    const double start = {_num(v["start"])}, end = {_num(v["end"])};
    const double duration = {_num(v["duration"])}, t_start = {_num(v["t_start"])};
    double x = (t - t_start) / duration;
    int inside = (t > t_start) && (t < t_start + duration);
    int k, i;
    if (x < 0.0) x = 0.0;
    if (x > 1.0) x = 1.0;
    for (k = 0; k < 5; ++k) {{
        double value = BLEND[k][BLEND_SIZE[k] - 1];
        for (i = BLEND_SIZE[k] - 2; i >= 0; --i) value = BLEND[k][i] + value * x;
        value = value / DURATION_POW[k];
        r[k] = (k == 0 || inside) ? value : 0.0;
    }}
    r[0] = start + (end - start) * r[0];
    for (k = 1; k < 5; ++k) r[k] *= end - start;
}}
"""
    v = ref.values
    x0, vv = ref.tables["x_h0"], ref.tables["v"]
    rows = _matrix(
        "REFERENCE_ROWS",
        ref.tables["rows"],
        ("q_d", "q_d'", "q_d''", "q_d'''", "q_d''''"),
        ("q", "q'", "sin", "cos"),
    )
    if v["delta2"] > 0.0:
        modes = f"""    const double delta = {_num(v["delta"])};
    double fast = exp((mu + delta) * t), slow = exp((mu - delta) * t);
    double C = 0.5 * (fast + slow), S = 0.5 * (fast - slow) / delta;"""
    else:
        modes = f"""    const double delta = {_num(v["delta"])};
    double x = delta * t, decay = exp(mu * t);
    double C = decay * cos(x), S = decay * t * (x != 0.0 ? sin(x) / x : 1.0);"""
    return f"""{rows}
/* Filtered sinusoid q_d'' + a1 q_d' + a0 q_d = A sin(w t + phase) in closed form:
 * the particular sinusoid plus the homogeneous solution e^(F t) x_h(0). */
static void reference(double t, double r[5])
{{
    const double w = {_num(v["frequency"])}, phase = {_num(v["phase"])};
    const double a_s = {_num(v["a_s"])}, a_c = {_num(v["a_c"])};
    const double mu = {_num(v["mu"])};
    double s = sin(w * t + phase), c = cos(w * t + phase);
{modes}
    double X[4];
    int k, j;
    X[0] = a_s * s + a_c * c + (C * {_num(x0[0])} + S * {_num(vv[0])});
    X[1] = w * (a_s * c - a_c * s) + (C * {_num(x0[1])} + S * {_num(vv[1])});
    X[2] = s;
    X[3] = c;
    for (k = 0; k < 5; ++k) {{
        r[k] = 0.0;
        for (j = 0; j < 4; ++j) r[k] += REFERENCE_ROWS[k][j] * X[j];
    }}
}}
"""


def _law_source(model: ControllerModel) -> str:
    """``static double torque_law(const double v[4], q, theta, const double r[5])``."""
    p = model.law_params
    if model.law == 0:
        body = "    (void)q; (void)theta; (void)r;\n    return v[0];"
    elif model.law == 4:  # TorqueLaw.ESTIMATED, as flexjoint.control.law_kernel
        n = _num
        body = f"""    double z2 = v[1], z3 = v[2], q3 = v[3] - {n(p[8])} * cos(v[0]) * v[1];
    double e0 = v[0] - r[0], e1 = z2 - r[1], e2 = z3 - r[2], e3 = q3 - r[3];
    double u_e = {n(p[4])} * e0 + {n(p[5])} * e1 + {n(p[6])} * e2 + {n(p[7])} * e3;
    double ratio = ({n(p[12])} * e0 + {n(p[13])} * e1 + {n(p[14])} * e2 + {n(p[15])} * e3)
        / {n(p[11])}, xi_s;
    if (ratio > 1.0) ratio = 1.0;
    if (ratio < -1.0) ratio = -1.0;
    u_e -= {n(p[10])} * ratio;
    /* the converter (15) with the nominal [IJ/K, K, I, mgL/J] */
    xi_s = {n(p[3])} * (z2 * z2 * sin(q) - z3 * cos(q));
    return {n(p[0])} * (u_e + r[4] - xi_s) - {n(p[1])} * (q - theta)
        + {n(p[2])} * r[2];"""
    else:
        sliding = ""
        if model.law == 2:
            sliding = f"""    {{
        double ratio = v[3] / {_num(p[5])};
        if (ratio > 1.0) ratio = 1.0;
        if (ratio < -1.0) ratio = -1.0;
        u_e -= {_num(p[4])} * ratio;
    }}
"""
        body = f"""    double u_e = v[0], z2 = v[1], z3 = v[2], xi_s;
{sliding}    /* the converter (15) with the nominal [IJ/K, K, I, mgL/J] */
    xi_s = {_num(p[3])} * (z2 * z2 * sin(q) - z3 * cos(q));
    return {_num(p[0])} * (u_e + r[4] - xi_s) - {_num(p[1])} * (q - theta)
        + {_num(p[2])} * r[2];"""
    signature = "static double torque_law(const double v[4], double q, double theta,"
    return f"""{signature} const double r[5])
{{
{body}
}}
"""


def _feedforward_source(model: ControllerModel) -> str:
    """The nominal inverse dynamics along q_d, if the outputs use them."""
    if model.feedforward is None:
        return "#define HAS_FEEDFORWARD 0\n"
    p = model.nominal
    coefficients = _matrix(
        "FEEDFORWARD", model.feedforward, _padded(model.outputs), ("theta_d", "theta_d'", "tau_d")
    )
    return f"""#define HAS_FEEDFORWARD 1
{coefficients}
/* [theta_d, theta_d', tau_d] of the nominal model along q_d (4) */
static void motor_reference(const double r[5], double out[3])
{{
    const double J = {_num(p.J)}, K = {_num(p.K)}, I = {_num(p.I)}, mgL = {_num(p.mgL)};
    double s = sin(r[0]), c = cos(r[0]);
    double theta = r[0] + (J * r[2] + mgL * s) / K;
    double theta1 = r[1] + (J * r[3] + mgL * c * r[1]) / K;
    double theta2 = r[2] + (J * r[4] + mgL * (c * r[2] - s * (r[1] * r[1]))) / K;
    out[0] = theta;
    out[1] = theta1;
    out[2] = I * theta2 - K * (r[0] - theta);
}}
"""


def _padded(outputs: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(outputs) + tuple("(none)" for _ in range(4 - len(outputs)))


def source(model: ControllerModel, prefix: str, header_name: str) -> str:
    """The translation unit implementing :func:`header`'s entry points."""
    n, m = model.n, model.m
    states = model.states or ("(none)",)
    y_labels = model.inputs[:m]
    r_labels = model.inputs[m:]
    outputs = _padded(model.outputs)
    start_cols = ("q0", "theta0", *r_labels, "1")
    arrays = "".join(
        [
            _matrix("PHI", model.Phi, states, states),
            _matrix("GAMMA_Y", model.Gamma_y, states, y_labels),
            _vector("GAMMA_TAU", model.gamma_tau, states),
            _vector("GAMMA_DEFICIT", model.gamma_deficit, states),
            _matrix("GAMMA_R", model.Gamma_r, states, r_labels),
            _matrix("C_D", model.C, outputs, states),
            _matrix("D_Y", model.D_y, outputs, y_labels),
            _matrix("D_R", model.D_r, outputs, r_labels),
            _matrix("START_MAP", model.start_map, states, start_cols),
            _matrix("START_INVERSE", model.start_inverse, states, states),
            _matrix("START_SHIFT", model.start_shift, states, (*y_labels, *r_labels)),
        ]
    )
    first, last = model.frozen
    features = "y[2] = sin(y[0]);" if m > 2 else ""
    return f"""/* Exported by flexjoint: controller {model.name!r}, discretised by {model.method}
 * at Ts = {model.sample_time!r} s. C99, no allocation, libm: sin, cos, exp. */
#include "{header_name}"

#include <math.h>

#define N_STATES {n}
#define N_MEASURED {m}
#define SAMPLE_TIME {_num(model.sample_time)}
#define TORQUE_LIMIT {_num(model.torque_limit)}
#define RATE_STEP {_num(model.rate_step)}
#define MEASUREMENT_BOUND {_num(model.measurement_bound)}
#define DELAY {1 if model.delay else 0}
#define FROZEN_FIRST {first}
#define FROZEN_LAST {last}

{arrays}
{_feedforward_source(model)}
{_reference_source(model.reference)}
{_law_source(model)}
static double magnitude(double x) {{ return x < 0.0 ? -x : x; }}
static int is_finite(double x) {{ return x - x == 0.0; }}

/* The reference's part of the outputs v (4) and of the state update (n). */
static void reference_parts(const double r[5], double out[4], double drive[])
{{
    int i, j;
#if HAS_FEEDFORWARD
    double motor[3];
    motor_reference(r, motor);
#endif
    for (i = 0; i < 4; ++i) {{
        out[i] = 0.0;
        for (j = 0; j < 5; ++j) out[i] += D_R[i][j] * r[j];
#if HAS_FEEDFORWARD
        for (j = 0; j < 3; ++j) out[i] += FEEDFORWARD[i][j] * motor[j];
#endif
    }}
    for (i = 0; i < N_STATES; ++i) {{
        drive[i] = 0.0;
        for (j = 0; j < 5; ++j) drive[i] += GAMMA_R[i][j] * r[j];
    }}
}}

void {prefix}_reset({prefix}_controller *c, double q0, double theta0)
{{
    double r[5], s[N_MEASURED + 5], x0[N_STATES + 1], e[8], y[3];
    int i, j;
    if (!is_finite(q0)) q0 = 0.0;
    if (!is_finite(theta0)) theta0 = 0.0;
    reference(0.0, r);
    e[0] = q0;
    e[1] = theta0;
    for (j = 0; j < 5; ++j) e[2 + j] = r[j];
    e[7] = 1.0;
    y[0] = q0;
    y[1] = theta0;
    y[2] = 0.0;
    {features}
    for (j = 0; j < N_MEASURED; ++j) s[j] = y[j];
    for (j = 0; j < 5; ++j) s[N_MEASURED + j] = r[j];
    for (i = 0; i < N_STATES; ++i) {{
        x0[i] = 0.0;
        for (j = 0; j < 8; ++j) x0[i] += START_MAP[i][j] * e[j];
        for (j = 0; j < N_MEASURED + 5; ++j) x0[i] -= START_SHIFT[i][j] * s[j];
    }}
    for (i = 0; i < N_STATES; ++i) {{
        c->xi[i] = 0.0;
        for (j = 0; j < N_STATES; ++j) c->xi[i] += START_INVERSE[i][j] * x0[j];
        c->scratch[i] = 0.0;
    }}
    c->held_q = q0;
    c->held_theta = theta0;
    c->last_command = 0.0;
    c->last_deficit = 0.0;
    for (i = 0; i < 4; ++i) c->outputs[i] = 0.0;
    c->bad_q = c->bad_theta = c->limited = c->faults = 0.0;
    c->k = 0;
    c->target = 0.0;
    c->has_target = 0;
}}

/* the reference of sample k: the set-point of set_target, or the built-in one */
static void current_reference(const {prefix}_controller *c, double r[5])
{{
    int j;
    if (c->has_target) {{
        r[0] = c->target;
        for (j = 1; j < 5; ++j) r[j] = 0.0;
    }} else {{
        reference((double)c->k * SAMPLE_TIME, r);
    }}
}}

static double advance({prefix}_controller *c, double q, double theta, const double r[5]);

double {prefix}_step({prefix}_controller *c, double q, double theta)
{{
    double r[5];
    current_reference(c, r);
    return advance(c, q, theta, r);
}}

int {prefix}_set_target({prefix}_controller *c, double q_target)
{{
    if (!is_finite(q_target) || magnitude(q_target) > MEASUREMENT_BOUND) return -1;
    c->target = q_target;
    c->has_target = 1;
    return 0;
}}

double {prefix}_step_reference({prefix}_controller *c, double q, double theta,
                               const double r[5])
{{
    int j;
    for (j = 0; j < 5; ++j) {{
        if (!is_finite(r[j])) {{
            c->faults += 1.0;
            return {prefix}_step(c, q, theta);
        }}
    }}
    return advance(c, q, theta, r);
}}

/* one sample: reading guard, outputs, law, limiter, state update */
static double advance({prefix}_controller *c, double q, double theta, const double r[5])
{{
    double out[4], drive[N_STATES + 1], y[3];
    double demanded, previous, command, deficit, held_tau, held_deficit;
    int i, j;
    reference_parts(r, out, drive);
    if (magnitude(q) <= MEASUREMENT_BOUND) c->held_q = q; else c->bad_q += 1.0;
    if (magnitude(theta) <= MEASUREMENT_BOUND) c->held_theta = theta; else c->bad_theta += 1.0;
    y[0] = c->held_q;
    y[1] = c->held_theta;
    y[2] = 0.0;
    {features}
    for (i = 0; i < 4; ++i) {{
        double acc = out[i];
        for (j = 0; j < N_STATES; ++j) acc += C_D[i][j] * c->xi[j];
        for (j = 0; j < N_MEASURED; ++j) acc += D_Y[i][j] * y[j];
        c->outputs[i] = acc;
    }}
    demanded = torque_law(c->outputs, y[0], y[1], r);
    previous = c->last_command;
    if (!is_finite(demanded)) {{
        c->faults += 1.0;
        demanded = previous;
    }}
    command = demanded;
    if (command < previous - RATE_STEP) command = previous - RATE_STEP;
    if (command > previous + RATE_STEP) command = previous + RATE_STEP;
    if (command < -TORQUE_LIMIT) command = -TORQUE_LIMIT;
    if (command > TORQUE_LIMIT) command = TORQUE_LIMIT;
    if (command != demanded) c->limited += 1.0;
    deficit = demanded - command;
    /* the torque acting until the next sample: this command, or the last one */
    held_tau = DELAY ? previous : command;
    held_deficit = DELAY ? c->last_deficit : deficit;
    c->last_command = command;
    c->last_deficit = deficit;
    for (i = 0; i < N_STATES; ++i) {{
        double acc = drive[i] + GAMMA_TAU[i] * held_tau + GAMMA_DEFICIT[i] * held_deficit;
        for (j = 0; j < N_STATES; ++j) acc += PHI[i][j] * c->xi[j];
        for (j = 0; j < N_MEASURED; ++j) acc += GAMMA_Y[i][j] * y[j];
        c->scratch[i] = acc;
    }}
    if (deficit != 0.0 && FROZEN_LAST > FROZEN_FIRST) {{
        /* conditional integration: hold the estimate where its update would push
         * the demand further past the limit */
        double push = 0.0;
        for (i = FROZEN_FIRST; i < FROZEN_LAST; ++i) push += C_D[0][i] * (c->scratch[i] - c->xi[i]);
        if (push * deficit > 0.0)
            for (i = FROZEN_FIRST; i < FROZEN_LAST; ++i) c->scratch[i] = c->xi[i];
    }}
    for (i = 0; i < N_STATES; ++i) c->xi[i] = c->scratch[i];
    c->k += 1;
    return command;
}}
"""
