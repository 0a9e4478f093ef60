"""Every committed notebook is a lesson: goals, paper references, deviations, exercises, summary."""

import importlib
import re

import nbformat
import pytest

from nerffeat_lite.course.learner_copy import solution_count
from nerffeat_lite.course.markdown_figures import unsupported_figures
from nerffeat_lite.experiments.series import series_notebooks

NOTEBOOKS = series_notebooks()
ORIENTATION = "00_synthetic_objects.ipynb"


def _read(path):
    return nbformat.read(path, as_version=4)


def _markdown(notebook):
    return "\n".join(c.source for c in notebook.cells if c.cell_type == "markdown")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_lesson_has_goals_paper_references_deviations_and_a_summary(path):
    notebook = _read(path)
    assert "Learning goals" in notebook.cells[0].source
    markdown = _markdown(notebook)
    assert re.search(r"paper, (Sec\.|Eq\.|Table|supplementary)", markdown), "no paper reference"
    assert "| Step | Paper | This series | Why |" in markdown, "no deviations table"
    assert "$" in markdown, "no equation"
    last_headings = [c.source for c in notebook.cells[-3:] if c.cell_type == "markdown"]
    assert any(re.search(r"^#+ .*Summary", s, re.MULTILINE) for s in last_headings)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_lesson_links_to_the_orientation(path):
    markdown = _markdown(_read(path))
    if path.name == ORIENTATION:
        for heading in ("## The pipeline", "## Three frames", "## Glossary"):
            assert heading in markdown
    else:
        assert f"{ORIENTATION}#glossary" in markdown


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_every_exercise_has_a_solution_and_a_tested_check(path):
    notebook = _read(path)
    number = path.name[:2]
    assert solution_count(notebook) >= 2
    code = "\n".join(c.source for c in notebook.cells if c.cell_type == "code")
    called = set(re.findall(rf"lesson{number}\.(check_\w+)\(", code))
    assert len(called) >= 2, "fewer than two exercise checks"
    module = importlib.import_module(f"nerffeat_lite.course.checks.lesson{number}")
    assert called <= set(dir(module))
    outputs = "".join(
        o.get("text", "") for c in notebook.cells if c.cell_type == "code" for o in c.outputs
    )
    assert len(re.findall(rf"Exercise {number}\.\d+ passed", outputs)) >= len(called)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_no_measured_figure_is_typed_by_hand(path):
    problems = unsupported_figures(_read(path))
    assert not problems, "\n".join(f"cell {p.cell}: {p.figure} in '{p.line}'" for p in problems)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_outputs_hold_no_errors_or_warnings(path):
    for index, cell in enumerate(_read(path).cells):
        for output in cell.get("outputs", []):
            assert output.output_type != "error", f"cell {index}"
            if output.output_type == "stream" and output.name == "stderr":
                assert "Warning" not in output.text, f"cell {index}: {output.text[:200]}"
