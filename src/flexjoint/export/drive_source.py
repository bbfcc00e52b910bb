"""C99 of a DC-motor drive: the torque command to a voltage, as the sampled engines do.

A header only (``static`` functions, no heap, no libm): ``fj_drive_reset(&d, theta)``
with the first motor reading, then each sample ``V = fj_drive_voltage(&d, tau,
theta)`` with the torque the controller's step returned and the motor reading it
read. The velocity estimate is the readings' backward difference through the
drive's first-order low-pass, ``V = clip((τ + b·ω̂)/a, ±V_max)``
(:class:`~flexjoint.model.actuator.DCMotor`); the same arithmetic as
:mod:`flexjoint.sim.sampled_kernel`, so that the voltage times ``a`` is the held
torque the engine applied.
"""

from __future__ import annotations

from ..model.actuator import DCMotor
from .c_source import _num

DRIVE_HEADER = "flexjoint_drive.h"


def drive_header(motor: DCMotor, sample_time: float, prefix: str) -> str:
    """The header of ``motor`` at ``sample_time`` (s), its identifiers prefixed ``prefix``."""
    guard = f"{prefix.upper()}_FLEXJOINT_DRIVE_H"
    Ts = sample_time
    smoothing = Ts / (motor.velocity_filter + Ts)
    p = prefix
    return f"""/* DC-motor drive of the exported controller: torque command (N m) to voltage (V).
 * tau = a V - b theta_dot; a = eta_g eta_m K_g k_t / R_m, b = a K_g k_m.
 * Written by flexjoint export; C99, no heap, no libm. */
#ifndef {guard}
#define {guard}

#define {p.upper()}_DRIVE_A {_num(motor.torque_per_volt)} /* N m / V */
#define {p.upper()}_DRIVE_B {_num(motor.back_emf_damping)} /* N m s / rad: back-EMF */
#define {p.upper()}_DRIVE_V_MAX {_num(motor.voltage_limit)} /* V */
#define {p.upper()}_DRIVE_STALL {_num(motor.stall_torque)} /* N m: a V_max */
#define {p.upper()}_DRIVE_TS {_num(Ts)} /* s */
#define {p.upper()}_DRIVE_SMOOTHING {_num(smoothing)} /* Ts / (T_f + Ts), T_f = {
    _num(motor.velocity_filter)} s */

typedef struct {{
    double theta_before; /* the last motor reading, rad */
    double omega;        /* the filtered motor velocity, rad/s */
    int started;
}} {p}_drive;

static void {p}_drive_reset({p}_drive *d, double theta)
{{
    d->theta_before = theta;
    d->omega = 0.0;
    d->started = 0;
}}

/* The voltage for the torque tau (N m) at the motor reading theta (rad), each sample. */
static double {p}_drive_voltage({p}_drive *d, double tau, double theta)
{{
    double held;
    if (d->started) {{
        d->omega += {p.upper()}_DRIVE_SMOOTHING
            * ((theta - d->theta_before) / {p.upper()}_DRIVE_TS - d->omega);
    }}
    d->started = 1;
    d->theta_before = theta;
    held = tau + {p.upper()}_DRIVE_B * d->omega;
    if (held > {p.upper()}_DRIVE_STALL) held = {p.upper()}_DRIVE_STALL;
    if (held < -{p.upper()}_DRIVE_STALL) held = -{p.upper()}_DRIVE_STALL;
    return held / {p.upper()}_DRIVE_A;
}}

#endif
"""
