"""HTML tables for notebooks: the ``_repr_html_`` of results, designs and certificates.

Plain ``<table>`` markup with every cell escaped, so Jupyter, VS Code and any page
that embeds it show the same table; no style sheet, no script.
"""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

import numpy as np
from numpy.typing import ArrayLike


def html_table(
    title: str, rows: Sequence[Sequence[str]], head: Sequence[str] = ("", "value")
) -> str:
    """A captioned table: one ``<th>`` row of ``head``, then ``rows`` (text, escaped)."""
    header = "".join(f"<th>{escape(h)}</th>" for h in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(str(cell))}</td>" for cell in row) + "</tr>"
        for row in rows
    )
    return (
        f"<table><caption>{escape(title)}</caption><thead><tr>{header}</tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )


def poles_text(poles: ArrayLike) -> str:
    """Poles as ``-9.1324±0.4278j, -11.779`` (conjugate pairs once), rad/s."""
    values = np.asarray(poles, dtype=complex)
    values = values[np.lexsort((values.imag, values.real))]
    parts = [
        f"{p.real:.5g}" if p.imag == 0 else f"{p.real:.5g}±{abs(p.imag):.4g}j"
        for p in values
        if p.imag >= 0
    ]
    return ", ".join(parts) + " rad/s"


def verdict(ok: bool) -> str:
    return "certified" if ok else "NOT certified"
