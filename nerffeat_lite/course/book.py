"""A static HTML book of the executed notebooks, built with Jupyter Book, and a check of its pages.

Usage::

    python -m nerffeat_lite.course.book [--out outputs/book]

The book's source is assembled in ``OUT/source`` as the repository lays it out (the settings and
introduction of ``docs/book``, the committed notebooks under ``notebooks/``, the records
``docs/decisions.md`` and ``docs/measurements.md``, which the notebooks link to, a table of
contents in the notebooks' order) and built into ``OUT/html``; nothing is executed. The check
then requires a page per notebook, every image a page shows, and every internal link's target
file and anchor.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

from nerffeat_lite.experiments.series import NOTEBOOK_DIR, series_notebooks

__all__ = ["BOOK_SETTINGS", "book_problems", "build_book", "main"]

BOOK_SETTINGS = NOTEBOOK_DIR.parent / "docs" / "book"
RECORDS = ("decisions", "measurements")


def _table_of_contents(notebooks: list[Path]) -> str:
    lessons = "".join(f"      - file: notebooks/{path.stem}\n" for path in notebooks)
    records = "".join(f"      - file: docs/{name}\n" for name in RECORDS)
    return (
        "format: jb-book\nroot: intro\nparts:\n"
        f"  - caption: The series\n    chapters:\n{lessons}"
        f"  - caption: Records\n    chapters:\n{records}"
    )


def build_book(out: Path, notebooks: Path = NOTEBOOK_DIR, settings: Path = BOOK_SETTINGS) -> Path:
    """Build the book into ``out/html`` and return that folder.

    Raises:
        RuntimeError: Jupyter Book failed; the message holds the end of its log.
    """
    paths = series_notebooks(notebooks)
    if not paths:
        raise FileNotFoundError(f"{notebooks}: no notebooks NN_name.ipynb in this folder")
    source = out / "source"
    if source.exists():
        shutil.rmtree(source)
    source.mkdir(parents=True)
    for name in ("_config.yml", "intro.md"):
        shutil.copy(settings / name, source / name)
    (source / "notebooks").mkdir()
    for path in paths:
        shutil.copy(path, source / "notebooks" / path.name)
    (source / "docs").mkdir()
    for name in RECORDS:
        shutil.copy(settings.parent / f"{name}.md", source / "docs" / f"{name}.md")
    (source / "_toc.yml").write_text(_table_of_contents(paths))
    build = out / "build"
    if build.exists():
        shutil.rmtree(build)
    command = [str(Path(sys.executable).with_name("jupyter-book")), "build", str(source)]
    result = subprocess.run(
        [*command, "--path-output", str(build), "--builder", "html", "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    html = build / "_build" / "html"
    if result.returncode != 0 or not (html / "index.html").exists():
        raise RuntimeError(f"jupyter-book build failed:\n{(result.stdout + result.stderr)[-3000:]}")
    target = out / "html"
    if target.exists():
        shutil.rmtree(target)
    shutil.move(html, target)
    return target


class _PageParser(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.images: list[str] = []
        self.anchors: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = dict(attrs)
        if values.get("id"):
            self.anchors.add(values["id"])
        if tag == "a" and values.get("href"):
            self.links.append(values["href"])
        if tag == "img" and values.get("src"):
            self.images.append(values["src"])


def _parse(page: Path) -> _PageParser:
    parser = _PageParser()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


def book_problems(html: Path, notebooks: list[Path]) -> list[str]:
    """What is missing in the built book: pages, images, link targets and anchors, one per line."""
    problems = []
    for path in notebooks:
        if not (html / "notebooks" / f"{path.stem}.html").exists():
            problems.append(f"notebooks/{path.stem}.html: no page for {path.name}")
    parsed: dict[Path, _PageParser] = {}
    for page in sorted(html.rglob("*.html")):
        name = page.relative_to(html).as_posix()
        if name in {"genindex.html", "search.html"} or name.startswith(("_static/", "_sources/")):
            continue
        content = parsed.setdefault(page, _parse(page))
        for image in content.images:
            if image.startswith("data:"):
                continue
            if not (page.parent / unquote(urlsplit(image).path)).resolve().exists():
                problems.append(f"{name}: image {image} is missing")
        for link in content.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith("mailto:"):
                continue
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page
            if not target.exists():
                problems.append(f"{name}: link {link} points to a missing file")
                continue
            if parts.fragment and target.suffix == ".html":
                anchors = parsed.setdefault(target, _parse(target)).anchors
                if unquote(parts.fragment) not in anchors:
                    problems.append(f"{name}: link {link} points to a missing anchor")
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/book"))
    args = parser.parse_args(argv)
    html = build_book(args.out)
    problems = book_problems(html, series_notebooks())
    for problem in problems:
        print(problem, file=sys.stderr)
    if problems:
        return 1
    pages = len(list(html.glob("*.html")) + list(html.glob("*/*.html")))
    print(f"book: {html / 'index.html'} ({pages} pages)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
