"""Figures of simulation results, laid out like the paper's Fig. 4 and Fig. 5.

Uses matplotlib's object API (no pyplot state), so it works headless.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

if TYPE_CHECKING:  # results call plots, never the other way
    from collections.abc import Sequence

    from ..sim.result import BatchResult, SimulationResult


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
    names = ["angles", "velocities", "error", "velocity_error", "torque"]
    if not velocities:
        names = ["angles", "error", "torque"]
    panels = _panels(result)
    fig = Figure(figsize=(7.5, 2.1 * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True)
    for letter, ax, name in zip("abcde", axes, names, strict=False):
        heading, ylabel, lines = panels[name]
        for values, style, width, label in lines:
            ax.plot(result.t, values, style, lw=width, label=label)
        ax.set_ylabel(ylabel)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.grid(True, alpha=0.3)
        # beside the panel: over the curves it hid them (Fig. 5 (b))
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
        ax.set_title(f"({letter}) {heading}", loc="left", fontsize=10)
    axes[-1].set_xlabel("time (s)")
    if result.t.size:
        axes[-1].set_xlim(result.t[0], result.t[-1])
    fig.suptitle(title if title is not None else result.name)
    return fig


Line = tuple[NDArray[np.float64], str, float, str]


def _panels(result: SimulationResult) -> dict[str, tuple[str, str, list[Line]]]:
    """Title, y label and lines (values, style, width, legend) of each panel."""
    return {
        "angles": (
            "Angles",
            "angle (rad)",
            [
                (result.q_ref, "k--", 1.2, r"$q_d$"),
                (result.q, "-", 1.4, r"$q$"),
                (result.theta, "-", 1.0, r"$\theta$"),
            ],
        ),
        "velocities": (
            "Angular velocities",
            "velocity (rad/s)",
            [
                (result.q_ref_dot, "k--", 1.2, r"$\dot q_d$"),
                (result.q_dot, "-", 1.4, r"$\dot q$"),
                (result.theta_dot, "-", 1.0, r"$\dot\theta$"),
            ],
        ),
        "error": (
            "Angular error",
            "error (rad)",
            [
                (result.error, "-", 1.4, r"$e_1 = q - q_d$"),
            ],
        ),
        "velocity_error": (
            "Angular velocity error",
            "error (rad/s)",
            [
                (result.q_dot - result.q_ref_dot, "-", 1.4, r"$\dot q - \dot q_d$"),
            ],
        ),
        "torque": ("Control torque", "torque (N·m)", [(result.tau, "-", 1.4, r"$\tau$")]),
    }


def plot_batch(batch: BatchResult, runs: Sequence[int] | None = None, title: str = "") -> Figure:
    """Angle, error and torque of the chosen ``runs`` of a batch (all by default), each
    over its valid samples: the batch's counterpart of :func:`plot_result`."""
    chosen = range(batch.q.shape[0]) if runs is None else runs
    fig = Figure(figsize=(7.5, 6.9), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(batch.t, batch.q_ref, "k--", lw=1.0, label="$q_d$")
    for i in chosen:
        n = int(batch.n_valid[i])
        t = batch.t[:n]
        axes[0].plot(t, batch.q[i, :n], lw=0.8)
        axes[1].plot(t, batch.q[i, :n] - batch.q_ref[:n], lw=0.8)
        axes[2].plot(t, batch.tau[i, :n], lw=0.8)
    for ax, (heading, label) in zip(
        axes,
        (("(a) Link angles", "angle (rad)"), ("(b) Angular error", "error $q - q_d$ (rad)"),
         ("(c) Control torque", r"torque $\tau$ (N·m)")),
        strict=True,
    ):  # fmt: skip
        ax.set_title(heading, loc="left", fontsize=10)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axes[2].set_xlabel("time (s)")
    fig.suptitle(title or f"{len(chosen)} runs")
    return fig
