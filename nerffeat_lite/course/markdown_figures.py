"""Measured figures typed into a notebook's markdown that its outputs do not show.

A *figure* is a number written with a decimal point (``0.89``) or with a unit of measurement
(``95 %``, ``18 ms``, ``29.9 dB``, ``13 mm``, ``4 degrees``). Math (``$...$``), code spans and
links are skipped, as is any line that names the paper and any table whose header does (the
paper's own figures and settings are typed by hand). A
figure is supported when a number in the notebook's outputs or code rounds to it (percentages
also match fractions: ``95 %`` matches ``0.95``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import nbformat

__all__ = ["UnsupportedFigure", "markdown_figures", "notebook_numbers", "unsupported_figures"]

_SKIPPED = re.compile(
    r"```.*?```"  # fenced code
    r"|\$\$.*?\$\$|\$[^$\n]+\$"  # display and inline math
    r"|`[^`\n]*`"  # code spans
    r"|\]\([^)]*\)"  # link targets
    r"|<[^>\n]+>",  # HTML tags
    re.DOTALL,
)
_UNITS = r"%|ms|s|min|dB|mm|cm|px|degrees?|°|MB|GB"
_FIGURE = re.compile(rf"(?<![\w.])(?P<number>\d+(?:\.\d+)?)(?:\s?(?P<unit>{_UNITS}))?(?![\w.])")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
_PAPER = re.compile(r"paper|table \d|eq\.|equation|sec\.", re.IGNORECASE)


@dataclass(frozen=True)
class UnsupportedFigure:
    """A figure in markdown cell ``cell`` (0-based) that nothing in the notebook shows."""

    cell: int
    figure: str
    line: str


def markdown_figures(markdown: str) -> list[tuple[str, str, str]]:
    """``(number, unit, line)`` of each figure in ``markdown`` outside math, code, paper lines."""
    found = []
    paper_table = False
    previous_in_table = False
    for line in _SKIPPED.sub(" ", markdown).split("\n"):
        in_table = line.lstrip().startswith("|")
        if in_table and not previous_in_table:
            paper_table = bool(_PAPER.search(line))
        previous_in_table = in_table
        if _PAPER.search(line) or (in_table and paper_table):
            continue
        for match in _FIGURE.finditer(line):
            number, unit = match["number"], match["unit"] or ""
            if "." in number or unit:
                found.append((number, unit, line.strip()))
    return found


def _output_text(output) -> str:
    if output.get("output_type") == "stream":
        return output.get("text", "")
    if output.get("output_type") == "error":
        return ""
    data = output.get("data", {})
    return "\n".join(
        value if isinstance(value, str) else "".join(value)
        for key, value in data.items()
        if key.startswith("text/")
    )


def notebook_numbers(notebook: nbformat.NotebookNode) -> list[float]:
    """Every number in the notebook's code and in its text outputs."""
    texts = []
    for cell in notebook.cells:
        if cell.cell_type == "code":
            texts.append(cell.source)
            texts.extend(_output_text(output) for output in cell.get("outputs", []))
    return [float(token) for text in texts for token in _NUMBER.findall(text)]


def _decimals(number: str) -> int:
    return len(number.split(".")[1]) if "." in number else 0


def _supported(number: str, unit: str, values: list[float]) -> bool:
    target = float(number)
    digits = _decimals(number)
    candidates = [target] + ([target / 100.0] if unit == "%" else [])
    for value in values:
        for wanted, places in zip(candidates, (digits, digits + 2), strict=False):
            if math.isclose(round(abs(value), places), wanted, abs_tol=1e-12):
                return True
    return False


def unsupported_figures(notebook: nbformat.NotebookNode) -> list[UnsupportedFigure]:
    """The markdown figures of ``notebook`` that no output or code number supports."""
    values = notebook_numbers(notebook)
    problems = []
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "markdown":
            continue
        for number, unit, line in markdown_figures(cell.source):
            if not _supported(number, unit, values):
                problems.append(UnsupportedFigure(index, f"{number} {unit}".strip(), line))
    return problems
