"""``report.html``: a command's markdown report as one self-contained page.

The markdown is rendered by Python-Markdown; every image it links is read
from the report's folder and inlined as a data URI, and the style sheet is
embedded, so the page opens anywhere with no network and no sibling files.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

import markdown

from .._version import __version__

MEDIA_TYPES = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg"}

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 72rem;
       margin: 2rem auto; padding: 0 1.5rem; color: #1b1f24; line-height: 1.45; }
h1 { font-size: 1.6rem; border-bottom: 2px solid #3f51b5; padding-bottom: .3rem; }
h2 { font-size: 1.25rem; margin-top: 2.2rem; color: #283593; }
table { border-collapse: collapse; margin: 1rem 0; font-size: .9rem; }
th, td { border: 1px solid #c5cae9; padding: .3rem .6rem; text-align: left;
         vertical-align: top; }
th { background: #e8eaf6; }
tr:nth-child(even) td { background: #f7f8fc; }
td { font-variant-numeric: tabular-nums; }
img { max-width: 100%; height: auto; border: 1px solid #e0e0e0; margin: .5rem 0; }
code { background: #f1f3f4; padding: 0 .2rem; border-radius: 3px; }
footer { margin-top: 3rem; font-size: .8rem; color: #5f6368; }
"""

_IMG_SRC = re.compile(r'(<img\b[^>]*?\bsrc=")([^"]+)(")')


def _data_uri(folder: Path, source: str) -> str:
    """The image ``source`` (relative to ``folder``) as a data URI."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", source, re.IGNORECASE):
        raise ValueError(f"report image {source!r}: only local files are inlined")
    path = (folder / html.unescape(source)).resolve()
    media = MEDIA_TYPES.get(path.suffix.lower())
    if media is None:
        raise ValueError(f"report image {source!r}: allowed types are {sorted(MEDIA_TYPES)}")
    if not path.is_file():
        raise FileNotFoundError(f"report image {source!r} not found in {str(folder)!r}")
    encoded = base64.b64encode(path.read_bytes()).decode("ascii")
    return f"data:{media};base64,{encoded}"


def render_html(text: str, folder: Path, title: str) -> str:
    """The markdown ``text`` as a complete HTML page, images of ``folder`` inlined."""
    body = markdown.markdown(text, extensions=["tables"], output_format="html")
    body = _IMG_SRC.sub(lambda m: m.group(1) + _data_uri(folder, m.group(2)) + m.group(3), body)
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        f"{body}\n<footer>Written by flexjoint {html.escape(__version__)}.</footer>\n"
        "</body>\n</html>\n"
    )


def write_html(markdown_path: Path, title: str | None = None) -> Path:
    """Write ``report.html`` beside ``markdown_path``, from it; return the page's path.

    Parameters
    ----------
    markdown_path : Path
        A report written by a flexjoint command; the images it links are
        looked up relative to its folder.
    title : str, optional
        The page title; by default the report's first heading.
    """
    text = markdown_path.read_text(encoding="utf-8")
    if title is None:
        heading = re.search(r"^#\s+(.+)$", text, re.MULTILINE)
        title = heading.group(1).strip() if heading else markdown_path.stem
    page = render_html(text, markdown_path.parent, title)
    target = markdown_path.parent / "report.html"
    tmp = target.with_suffix(".html.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(target)
    return target
