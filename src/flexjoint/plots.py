"""Figures of simulation results, laid out like the paper's Fig. 4 and Fig. 5.

Uses matplotlib's object API (no pyplot state), so it works headless.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from .sim.result import SimulationResult


def plot_result(
    result: SimulationResult, velocities: bool | None = None, title: str | None = None
) -> Figure:
    """Stacked panels: angles, (velocities), angle error, (velocity error), torque.

    Parameters
    ----------
    result : SimulationResult
        A run with samples.
    velocities : bool, optional
        Add the velocity and velocity-error panels of Fig. 5 (b), (d).
        Default: for time-varying references only.
    title : str, optional
        Figure title; default the scenario name.

    Returns
    -------
    matplotlib.figure.Figure
        Fig. 4 (a)-(c) for a set-point, Fig. 5 (a)-(e) for a trajectory.
    """
    if velocities is None:
        velocities = bool(result.t.size) and float(abs(result.q_ref_dot).max()) > 0.0
    panels = ["angles", "velocities", "error", "velocity_error", "torque"]
    if not velocities:
        panels = ["angles", "error", "torque"]
    fig = Figure(figsize=(7.5, 2.1 * len(panels) + 0.6), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True)
    t = result.t
    for letter, (ax, panel) in zip("abcde", zip(axes, panels, strict=True), strict=False):
        if panel == "angles":
            ax.plot(t, result.q_ref, "k--", lw=1.2, label=r"$q_d$")
            ax.plot(t, result.q, lw=1.4, label=r"$q$")
            ax.plot(t, result.theta, lw=1.0, label=r"$\theta$")
            ax.set_ylabel("angle (rad)")
            name = "Angles"
        elif panel == "velocities":
            ax.plot(t, result.q_ref_dot, "k--", lw=1.2, label=r"$\dot q_d$")
            ax.plot(t, result.q_dot, lw=1.4, label=r"$\dot q$")
            ax.plot(t, result.theta_dot, lw=1.0, label=r"$\dot\theta$")
            ax.set_ylabel("velocity (rad/s)")
            name = "Angular velocities"
        elif panel == "error":
            ax.plot(t, result.error, lw=1.4, label=r"$e_1 = q - q_d$")
            ax.set_ylabel("error (rad)")
            name = "Angular error"
        elif panel == "velocity_error":
            ax.plot(t, result.q_dot - result.q_ref_dot, lw=1.4, label=r"$\dot q - \dot q_d$")
            ax.set_ylabel("error (rad/s)")
            name = "Angular velocity error"
        else:
            ax.plot(t, result.tau, lw=1.4, label=r"$\tau$")
            ax.set_ylabel("torque (N·m)")
            name = "Control torque"
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"({letter}) {name}", loc="left", fontsize=10)
    axes[-1].set_xlabel("time (s)")
    if t.size:
        axes[-1].set_xlim(t[0], t[-1])
    fig.suptitle(title if title is not None else result.name)
    return fig
