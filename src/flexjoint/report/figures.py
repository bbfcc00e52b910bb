"""Figures of simulation results, laid out like the paper's Fig. 4 and Fig. 5; an arm's
one column a joint.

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
        Fig. 4 (a)-(c) for a set-point, Fig. 5 (a)-(e) for a trajectory; for an arm
        :func:`plot_joints` (``velocities`` is not drawn there).
    """
    if result.joints > 1:
        return plot_joints(result, title=title)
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


def plot_joints(
    result: SimulationResult,
    without_estimate: SimulationResult | None = None,
    title: str | None = None,
) -> Figure:
    """One column per joint: (a) link angle and reference, (b) tracking error, (c) motor
    torque.

    Parameters
    ----------
    result : SimulationResult
        A run of one joint or of an arm.
    without_estimate : SimulationResult, optional
        The same scenario without the EID estimate, drawn dashed for comparison.
    title : str, optional
        Figure title; default the scenario name.
    """
    n = result.joints
    fig = Figure(figsize=(5.0 * n + 1.5, 7.2), layout="constrained")
    axes = fig.subplots(3, n, sharex=True, squeeze=False)
    runs = [(result, "-", "EID")]
    if without_estimate is not None:
        runs.append((without_estimate, "--", "no EID estimate"))
    for i in range(n):
        ax_q, ax_e, ax_tau = axes[:, i]
        ax_q.plot(result.t, result.joint(i).q_ref, "k:", lw=1.2, label="reference $q_d$")
        for run, style, label in runs:
            one = run.joint(i)
            ax_q.plot(one.t, one.q, style, lw=1.0, label=f"$q_{i + 1}$, {label}")
            ax_e.plot(one.t, one.error, style, lw=1.0, label=label)
            ax_tau.plot(one.t, one.tau, style, lw=1.0, label=label)
        ax_q.set_title(f"joint {i + 1}: (a) link angle", loc="left", fontsize=10)
        ax_e.set_title(f"joint {i + 1}: (b) error $q - q_d$", loc="left", fontsize=10)
        ax_tau.set_title(f"joint {i + 1}: (c) motor torque", loc="left", fontsize=10)
        ax_q.set_ylabel("rad")
        ax_e.set_ylabel("rad")
        ax_tau.set_ylabel("N·m")
        ax_tau.set_xlabel("time (s)")
        for ax in (ax_q, ax_e, ax_tau):
            ax.grid(True, alpha=0.3)
            ax.axhline(0.0, color="0.6", lw=0.6)
            ax.legend(fontsize=8, frameon=False)
        if result.t.size:
            ax_tau.set_xlim(result.t[0], result.t[-1])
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
    over its valid samples, one column a joint: the batch's counterpart of
    :func:`plot_result`."""
    chosen = range(batch.q.shape[0]) if runs is None else runs
    n = batch.joints
    fig = Figure(figsize=(7.5 if n == 1 else 5.0 * n + 1.5, 6.9), layout="constrained")
    grid = fig.subplots(3, n, sharex=True, squeeze=False)
    for j in range(n):
        one, axes = batch.joint(j), grid[:, j]
        axes[0].plot(one.t, one.q_ref, "k--", lw=1.0, label="$q_d$")
        for i in chosen:
            k = int(one.n_valid[i])
            t = one.t[:k]
            axes[0].plot(t, one.q[i, :k], lw=0.8)
            axes[1].plot(t, one.q[i, :k] - one.q_ref[:k], lw=0.8)
            axes[2].plot(t, one.tau[i, :k], lw=0.8)
        joint = "" if n == 1 else f"joint {j + 1}: "
        for ax, (heading, label) in zip(
            axes,
            (("(a) Link angles", "angle (rad)"), ("(b) Angular error", "error $q - q_d$ (rad)"),
             ("(c) Control torque", r"torque $\tau$ (N·m)")),
            strict=True,
        ):  # fmt: skip
            ax.set_title(joint + heading, loc="left", fontsize=10)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        axes[2].set_xlabel("time (s)")
    fig.suptitle(title or f"{len(chosen)} runs")
    return fig
