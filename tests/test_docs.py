"""The Python examples of the README and of every docs page run as written; the site's
link checker finds broken references."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest
from doc_blocks import PAGES, ROOT, blocks, matches, stated_outputs

BLOCKS = blocks("python")


def test_readme_has_python_examples() -> None:
    assert sum(where.startswith("README") for where, _ in BLOCKS) >= 1
    assert sum(text.count("# prints:") for _, text in BLOCKS) >= 10


def test_a_stated_output_is_read_from_its_statement() -> None:
    source = "x = 2\nprint(\n    x * 3\n)  # prints: 6\nprint(x)\n"
    assert [stated for _, stated in stated_outputs(source)] == [None, "6", None]


@pytest.mark.parametrize(("where", "source"), BLOCKS, ids=[where for where, _ in BLOCKS])
def test_docs_example_prints_what_its_comments_state(where: str, source: str) -> None:
    """Each statement runs as a user runs it (dont_inherit: without this file's
    ``__future__`` imports); what a ``# prints:`` line printed is compared with it."""
    namespace: dict[str, object] = {}
    printed_any = False
    for module, stated in stated_outputs(source):
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(module, where, "exec", dont_inherit=True), namespace)
        printed_any |= bool(out.getvalue().strip())
        if stated is not None:
            assert matches(stated, out.getvalue()), f"{where}: printed {out.getvalue()!r}"
    assert printed_any


def test_site_link_checker_finds_broken_images_and_links(tmp_path: Path) -> None:
    """The check ``make docs`` runs on the built site: a missing image, a missing page
    and a root-relative missing asset are reported; existing ones and URLs are not."""
    import sys

    sys.path.insert(0, str(ROOT / "tools"))
    from check_site_links import broken_references

    (tmp_path / "guide").mkdir()
    (tmp_path / "guide" / "index.html").write_text("<p>guide</p>")
    (tmp_path / "fig.png").write_bytes(b"png")
    (tmp_path / "index.html").write_text(
        '<img src="fig.png"><img src="gone.png"><a href="guide/">ok</a><a href="lost/">x</a>'
        '<a href="https://example.org/">web</a><a href="#top">top</a>'
        '<img src="data:image/png;base64,AAAA"><link href="/assets/none.css">'
    )
    found = {(tag, target) for _, tag, target in broken_references(tmp_path)}
    assert found == {("img", "gone.png"), ("a", "lost/"), ("link", "/assets/none.css")}


def _misindented_list_items(text: str) -> list[str]:
    """List items outside code blocks whose indent is not a multiple of four spaces."""
    found, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced and re.match(r" +[-*] ", line) and (len(line) - len(line.lstrip())) % 4:
            found.append(line)
    return found


def test_nested_list_items_are_indented_by_four_spaces() -> None:
    """The site is built by Python-Markdown, which renders a list nested by two spaces
    as a flat one (and runs the next items into a nested paragraph)."""
    assert _misindented_list_items("- a\n  - b\n```\n  - code\n```\n") == ["  - b"]
    assert _misindented_list_items("- a\n    - b\n        - c\n") == []
    bad = {page.name: _misindented_list_items(page.read_text(encoding="utf-8")) for page in PAGES}
    assert not {name: lines for name, lines in bad.items() if lines}
