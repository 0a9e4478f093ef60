"""The one exception type raised for every bad BOP input: a file, a folder or a value in them."""

from __future__ import annotations

import os

__all__ = ["BopError"]


class BopError(ValueError):
    """A problem with a BOP dataset or results file, reported as ``"<path>: <problem>"``.

    The message is always one line, so a command line tool can print it as is (exit code 2, no
    traceback). Line breaks inside ``problem`` are folded into single spaces.

    Args:
        path: The file or folder at fault.
        problem: What is wrong with it, in words (e.g. ``"cam_K of image 12 is singular"``).

    Attributes:
        path: The file or folder at fault, as given.
        problem: The problem on one line.

    Example:
        >>> str(BopError("data/train/000001/scene_camera.json", "missing file"))
        'data/train/000001/scene_camera.json: missing file'
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        problem = " ".join(str(problem).split())
        super().__init__(path, problem)
        self.path = path
        self.problem = problem

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"
