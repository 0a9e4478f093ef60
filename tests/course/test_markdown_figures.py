import nbformat

from nerffeat_lite.course.markdown_figures import markdown_figures, unsupported_figures


def _notebook(markdown, printed="", code=""):
    notebook = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell(code)
    cell.outputs = [nbformat.v4.new_output("stream", text=printed)]
    notebook.cells = [nbformat.v4.new_markdown_cell(markdown), cell]
    return notebook


def test_figures_are_decimals_or_numbers_with_units():
    found = markdown_figures("accuracy 0.89 after 2400 steps in 18 ms, 95 % of 40 views, 29.9 dB")
    assert [(number, unit) for number, unit, _ in found] == [
        ("0.89", ""),
        ("18", "ms"),
        ("95", "%"),
        ("29.9", "dB"),
    ]


def test_math_code_links_and_paper_lines_are_skipped():
    markdown = (
        "$\\alpha = 0.5$ and `tau = 0.07` and [v0.2](https://x.org/0.3)\n"
        "The paper reports 82.1 on LineMOD.\n"
        "| Step | Paper | This series | Why |\n|---|---|---|---|\n| crop | 224 px | 64 px | CPU |\n"
        "\n| Row | ADD |\n|---|---|\n| views | 0.85 |"
    )
    assert [number for number, _, _ in markdown_figures(markdown)] == ["0.85"]


def test_a_figure_the_outputs_print_is_supported_at_its_rounding():
    notebook = _notebook("accuracy 0.89, recall 95 %, 18 ms", printed="accuracy 0.8904 0.95 17.6")
    assert unsupported_figures(notebook) == []


def test_a_figure_in_the_code_is_a_setting_and_supported():
    assert unsupported_figures(_notebook("temperature 0.07", code="tau = 0.07")) == []


def test_a_typed_figure_that_no_output_shows_is_reported_with_its_cell_and_line():
    notebook = _notebook("intro\naccuracy 0.65 -> 0.58", printed="accuracy 0.890")
    problems = unsupported_figures(notebook)
    assert [(p.cell, p.figure, p.line) for p in problems] == [
        (0, "0.65", "accuracy 0.65 -> 0.58"),
        (0, "0.58", "accuracy 0.65 -> 0.58"),
    ]


def test_rounding_is_not_stretched():
    assert len(unsupported_figures(_notebook("0.89", printed="0.884"))) == 1
    assert len(unsupported_figures(_notebook("95 %", printed="0.94"))) == 1
