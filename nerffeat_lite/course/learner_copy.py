"""Learner copies of the notebooks: each exercise's reference solution replaced by a stub.

In the committed notebooks an exercise's solution sits between two marker lines::

    # BEGIN SOLUTION
    ...
    # END SOLUTION

CI executes the notebooks with these solutions, so the checks that follow them are tested. The
learner copy keeps everything else, replaces each block by a ``raise NotImplementedError`` at the
block's indentation and clears all outputs.

Usage::

    python -m nerffeat_lite.course.learner_copy OUT_DIR [--notebooks notebooks]
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import nbformat

from nerffeat_lite.errors import FileProblem

__all__ = ["BEGIN", "END", "learner_notebook", "learner_source", "main", "solution_count"]

BEGIN = "# BEGIN SOLUTION"
END = "# END SOLUTION"
_STUB = 'raise NotImplementedError("your solution here")'
_MARKER = re.compile(r"^(?P<indent>[ \t]*)(?P<marker># (BEGIN|END) SOLUTION)\s*$")


def learner_source(source: str) -> tuple[str, int]:
    """The cell source with every solution block replaced by a stub, and the number of blocks.

    Raises:
        ValueError: a marker without its partner, or nested blocks.
    """
    lines_out: list[str] = []
    blocks = 0
    inside = False
    for number, line in enumerate(source.split("\n"), start=1):
        match = _MARKER.match(line)
        if match and match["marker"] == BEGIN:
            if inside:
                raise ValueError(f"line {number}: {BEGIN} inside another solution block")
            inside = True
            blocks += 1
            lines_out.append(f"{match['indent']}{_STUB}")
        elif match:
            if not inside:
                raise ValueError(f"line {number}: {END} without {BEGIN}")
            inside = False
        elif not inside:
            lines_out.append(line)
    if inside:
        raise ValueError(f"{BEGIN} without {END}")
    return "\n".join(lines_out), blocks


def solution_count(notebook: nbformat.NotebookNode) -> int:
    """How many solution blocks the notebook's code cells hold."""
    return sum(
        learner_source(cell.source)[1] for cell in notebook.cells if cell.cell_type == "code"
    )


def learner_notebook(notebook: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """A copy of ``notebook`` with stubs instead of solutions and no outputs."""
    copy = nbformat.from_dict(notebook)
    for cell in copy.cells:
        if cell.cell_type != "code":
            continue
        cell.source, _ = learner_source(cell.source)
        cell.outputs = []
        cell.execution_count = None
    return copy


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="folder for the learner copies")
    parser.add_argument("--notebooks", type=Path, default=Path("notebooks"))
    args = parser.parse_args(argv)
    paths = sorted(args.notebooks.glob("[0-9][0-9]_*.ipynb"))
    if not paths:
        raise SystemExit(f"{args.notebooks}: no notebooks NN_name.ipynb in this folder")
    copies = []
    for path in paths:
        notebook = nbformat.read(path, as_version=4)
        try:
            copies.append((path.name, learner_notebook(notebook), solution_count(notebook)))
        except ValueError as error:
            raise SystemExit(str(FileProblem(path, str(error)))) from None
    args.out.mkdir(parents=True, exist_ok=True)
    for name, copy, blocks in copies:
        nbformat.write(copy, args.out / name)
        print(f"{args.out / name}: {blocks} exercise stubs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
