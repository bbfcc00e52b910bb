"""Checks of a ``report.html`` with the standard library's parser (independent of the
markdown renderer that wrote it): self-contained, and units on every table."""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

LABEL_COLUMNS = {"controller", "plant", "status", "quantity", "metric", ""}
"""Header cells that name rows rather than hold numbers."""
UNIT = re.compile(r"\(([^()]*)\)\s*$")
"""A numeric column's heading ends with its unit in parentheses, e.g. ``IAE (rad·s)``."""


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.resources: list[str] = []
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None
        self._row: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if tag == "img":
            self.images.append(values.get("src") or "")
        for key in ("src", "href"):
            if tag != "img" and values.get(key):
                self.resources.append(f"<{tag} {key}={values[key]}>")
        if tag in ("script", "link", "iframe", "object", "embed"):
            self.resources.append(tag)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self._row = []
        elif tag in ("th", "td"):
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("th", "td") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.tables[-1].append(self._row)
            self._row = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


def check_report(path: Path) -> list[list[list[str]]]:
    """Assert the page is self-contained and every table carries units; return its tables.

    Units: a table has a ``unit`` column with a non-empty cell in every row, or
    every heading outside :data:`LABEL_COLUMNS` ends with ``(unit)``.
    """
    text = path.read_text(encoding="utf-8")
    page = _Page()
    page.feed(text)
    assert text.startswith("<!DOCTYPE html>")
    assert page.images, f"{path}: no figure"
    for src in page.images:
        assert src.startswith("data:image/png;base64,") and len(src) > 1000, src[:60]
    assert not page.resources, f"{path}: external resources {page.resources}"
    assert page.tables, f"{path}: no table"
    for table in page.tables:
        head, *rows = table
        assert rows, f"{path}: empty table {head}"
        if "unit" in head:
            column = head.index("unit")
            assert all(row[column] for row in rows), f"{path}: a row without unit in {head}"
        else:
            for cell in head:
                assert cell in LABEL_COLUMNS or UNIT.search(cell), f"{path}: {cell!r} has no unit"
        for row in rows:
            assert not any(re.fullmatch(r"(?i)nan|inf|-inf|n/a|none|null", c) for c in row), row
    return page.tables
