"""Check a built site: every local image and link of every page resolves to a file.

``python tools/check_site_links.py build/site`` prints each broken reference
(page, tag, target) and exits 1 if there is one; external URLs, anchors on the
same page and ``data:`` images are not fetched.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _References(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.found: list[tuple[str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        key = {"img": "src", "a": "href", "link": "href", "script": "src"}.get(tag)
        value = dict(attrs).get(key) if key else None
        if value:
            self.found.append((tag, value))


def broken_references(site: Path) -> list[tuple[str, str, str]]:
    """``(page, tag, target)`` of every local reference that names no file in ``site``."""
    broken = []
    for page in sorted(site.rglob("*.html")):
        parser = _References()
        parser.feed(page.read_text(encoding="utf-8"))
        for tag, target in parser.found:
            parts = urlsplit(target)
            if parts.scheme or parts.netloc or not parts.path:  # external, data:, #anchor
                continue
            base = site if parts.path.startswith("/") else page.parent  # root-relative (404)
            path = (base / unquote(parts.path).lstrip("/")).resolve()
            if path.is_dir():
                path = path / "index.html"
            if not path.is_file():
                broken.append((str(page.relative_to(site)), tag, target))
    return broken


def main(argv: list[str]) -> int:
    site = Path(argv[0] if argv else "build/site")
    pages = list(site.rglob("*.html"))
    if not pages:
        print(f"check_site_links: no pages under {site}", file=sys.stderr)
        return 1
    broken = broken_references(site)
    for page, tag, target in broken:
        print(f"{page}: <{tag}> {target} not found", file=sys.stderr)
    images = sum(page.read_text(encoding="utf-8").count("<img") for page in pages)
    print(f"check_site_links: {len(pages)} pages, {images} images, {len(broken)} broken")
    return 1 if broken else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
