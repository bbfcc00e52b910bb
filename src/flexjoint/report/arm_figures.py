"""Figures of arm runs: one column per joint (angles, error, torque), optionally against
the same controller without the EID estimate.

matplotlib's object API (no pyplot state), so it works headless.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from matplotlib.figure import Figure

if TYPE_CHECKING:  # results call plots, never the other way
    from ..sim.arm_result import ArmResult


def plot_arm_result(
    result: ArmResult, without_estimate: ArmResult | None = None, title: str | None = None
) -> Figure:
    """Per joint: (a) link angle and reference, (b) tracking error, (c) motor torque.

    Parameters
    ----------
    result : ArmResult
    without_estimate : ArmResult, optional
        The same scenario without the EID estimate, drawn dashed for comparison.
    title : str, optional
        Figure title; default the scenario name.
    """
    n = result.n
    fig = Figure(figsize=(5.0 * n + 1.5, 7.2), layout="constrained")
    axes = fig.subplots(3, n, sharex=True, squeeze=False)
    runs = [(result, "-", "EID")]
    if without_estimate is not None:
        runs.append((without_estimate, "--", "no EID estimate"))
    for i in range(n):
        ax_q, ax_e, ax_tau = axes[:, i]
        ax_q.plot(result.t, result.reference[i, 0], "k:", lw=1.2, label="reference $q_d$")
        for run, style, label in runs:
            ax_q.plot(run.t, run.q[:, i], style, lw=1.0, label=f"$q_{i + 1}$, {label}")
            ax_e.plot(run.t, run.error[:, i], style, lw=1.0, label=label)
            ax_tau.plot(run.t, run.tau[:, i], style, lw=1.0, label=label)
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
