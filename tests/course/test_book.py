import json
import re

import pytest

from nerffeat_lite.course.book import book_problems, build_book
from nerffeat_lite.experiments.series import series_notebooks


@pytest.fixture(scope="module")
def book(tmp_path_factory):
    return build_book(tmp_path_factory.mktemp("book"))


def test_the_book_has_every_page_image_and_link_target(book):
    assert book_problems(book, series_notebooks()) == []


def test_each_chapter_shows_the_figures_of_its_notebook(book):
    for path in series_notebooks():
        cells = json.loads(path.read_text())["cells"]
        figures = sum(
            "image/png" in output.get("data", {})
            for cell in cells
            for output in cell.get("outputs", [])
        )
        page = (book / "notebooks" / f"{path.stem}.html").read_text()
        assert len(re.findall(r"<img [^>]*src=\"\.\./_images/", page)) == figures, path.name


def test_math_is_rendered_by_a_mathjax_served_with_the_book(book):
    page = (book / "notebooks" / "01_volume_rendering.html").read_text()
    script = re.search(r"<script [^>]*src=\"([^\"]*mathjax[^\"]*)\"", page)
    assert script and not script.group(1).startswith("http")
    assert (book / "notebooks" / script.group(1)).resolve().exists()
    assert "\\(" in page or "\\[" in page or "math notranslate" in page


def test_missing_pages_images_and_anchors_are_reported(tmp_path):
    (tmp_path / "notebooks").mkdir()
    page = tmp_path / "intro.html"
    page.write_text(
        '<a href="notebooks/00_synthetic_objects.html#glossary">a</a><a href="gone.html">b</a>'
        '<a href="#here">c</a><img src="_images/none.png"><p id="here"></p>'
    )
    (tmp_path / "notebooks" / "00_synthetic_objects.html").write_text(
        '<h2 id="frames"></h2><a href="../docs/decisions.html">d</a>'
    )
    notebooks = [tmp_path / "00_synthetic_objects.ipynb", tmp_path / "01_missing.ipynb"]
    assert book_problems(tmp_path, notebooks) == [
        "notebooks/01_missing.html: no page for 01_missing.ipynb",
        "intro.html: image _images/none.png is missing",
        "intro.html: link notebooks/00_synthetic_objects.html#glossary points to a missing anchor",
        "intro.html: link gone.html points to a missing file",
        "notebooks/00_synthetic_objects.html: link ../docs/decisions.html points to a missing file",
    ]
