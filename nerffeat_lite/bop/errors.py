"""The one exception type raised for every bad BOP input: a file, a folder or a value in them."""

from __future__ import annotations

from nerffeat_lite.errors import FileProblem

__all__ = ["BopError"]


class BopError(FileProblem):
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
