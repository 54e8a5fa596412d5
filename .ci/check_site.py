"""Check a built documentation site: every figure a page shows or links is in the build.

    python .ci/check_site.py SITE_DIR

Reads every HTML page under SITE_DIR; each local ``<img src>`` and each ``<a href>`` to an
image or PDF must name a file of the build, and the report page must show its figures as
links to their full-size files. Exit 1 with the missing files listed, else 0.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

FIGURE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".gif")
#: the validation report's page (docs/report/report.md)
REPORT_PAGE = Path("report/report/index.html")


class _Links(HTMLParser):
    """The local image sources and figure links of one page, and the images inside links."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []
        self.linked_images: list[str] = []
        self._open_links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if tag == "a":
            self._open_links.append(values.get("href") or "")
            if (values.get("href") or "").lower().endswith(FIGURE_SUFFIXES):
                self.links.append(values["href"] or "")
        elif tag == "img" and values.get("src"):
            self.images.append(values["src"] or "")
            if any(href.lower().endswith(FIGURE_SUFFIXES) for href in self._open_links):
                self.linked_images.append(values["src"] or "")

    def handle_endtag(self, tag: str) -> None:
        if tag == "a" and self._open_links:
            self._open_links.pop()


def _local(url: str) -> bool:
    parts = urlsplit(url)
    return not parts.scheme and not parts.netloc and not url.startswith(("#", "data:"))


def check(site: Path) -> list[str]:
    """Problems found: missing files, and report figures that are not links."""
    problems = []
    pages = sorted(site.rglob("*.html"))
    if not pages:
        return [f"{site} holds no HTML pages"]
    for page in pages:
        parser = _Links()
        parser.feed(page.read_text(encoding="utf-8"))
        for url in parser.images + parser.links:
            if not _local(url):
                continue
            target = (page.parent / unquote(urlsplit(url).path)).resolve()
            if not target.is_file():
                problems.append(f"{page.relative_to(site)}: {url} is not in the build")
        if page.relative_to(site) == REPORT_PAGE:
            figures = [src for src in parser.images if "figures/" in src]
            bare = sorted(set(figures) - set(parser.linked_images))
            problems += [f"{page.relative_to(site)}: {src} is not a link to its full size"
                         for src in bare]
            if not figures:
                problems.append(f"{page.relative_to(site)} shows no figures")
    if not (site / REPORT_PAGE).is_file():
        problems.append(f"{REPORT_PAGE} is not in the build")
    return problems


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    problems = check(Path(sys.argv[1]))
    for line in problems:
        print(line, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
