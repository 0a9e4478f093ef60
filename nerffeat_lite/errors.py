"""The base of the package's input errors: one line naming the file and the problem."""

from __future__ import annotations

import os

__all__ = ["FileProblem"]


class FileProblem(ValueError):
    """A bad input file or folder, reported as ``"<path>: <problem>"`` on one line.

    Line breaks inside ``problem`` are folded into single spaces, so a command-line tool can print
    the message as is (exit code 2, no traceback).

    Args:
        path: The file or folder at fault.
        problem: What is wrong with it, in words.

    Attributes:
        path: The file or folder at fault, as given.
        problem: The problem on one line.
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        problem = " ".join(str(problem).split())
        super().__init__(path, problem)
        self.path = path
        self.problem = problem

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"
