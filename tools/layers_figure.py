"""The docs' picture of the layers (``docs/figures/architecture/layers.png``), drawn
from the package's own imports by ``tools/layers.py``: one band per layer, bottom-up,
its modules inside, and how many imports reach down from it."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layers import LAYERS, LEAVES, graph, layer


def draw(path: Path) -> None:
    """Write the figure to ``path``."""
    edges = graph()
    fig = Figure(figsize=(11, 9.5), layout="constrained")
    ax = fig.subplots()
    n = len(LAYERS)
    for index, (title, _) in enumerate(LAYERS):
        inside = [m for m in edges if layer(m) == index]
        names = sorted(m.removeprefix("flexjoint.") or "flexjoint" for m in inside)
        down = sum(1 for m in edges if layer(m) == index for t in edges[m] if layer(t) < index)
        y = index
        ax.add_patch(
            matplotlib.patches.FancyBboxPatch(
                (0.0, y + 0.08), 10.0, 0.84, boxstyle="round,pad=0.02",
                facecolor=matplotlib.cm.Blues(0.15 + 0.6 * index / n), edgecolor="0.3",
            )
        )  # fmt: skip
        shown = ", ".join(
            f"{name}*" if f"flexjoint.{name}" in LEAVES else name for name in names
        )
        ax.text(0.15, y + 0.72, f"{index}  {title}", fontsize=11, weight="bold", va="center")
        ax.text(
            0.15, y + 0.38, "\n".join(textwrap.wrap(shown, 150)), fontsize=7, va="center",
            family="monospace",
        )  # fmt: skip
        if index:
            ax.text(9.85, y + 0.72, f"{down} imports down", fontsize=8, ha="right", va="center")
    ax.set_xlim(-0.1, 10.1)
    ax.set_ylim(-0.05, n + 0.05)
    ax.axis("off")
    ax.set_title(
        "flexjoint's layers, bottom-up: a module imports its own layer or below "
        "(* a leaf any layer may call)",
        fontsize=11,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    draw(Path(sys.argv[1] if len(sys.argv) > 1 else "layers.png"))
