"""Atomic file writes: a reader sees the old file or the complete new one, never a partial one."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from nerffeat_lite.errors import FileProblem

__all__ = ["atomic_write", "check_writable_folder"]


@contextmanager
def atomic_write(path: str | os.PathLike[str], binary: bool = False) -> Iterator[IO]:
    """Write through a temporary sibling of ``path``, renamed onto it when the block succeeds.

    The data is flushed and fsynced before the rename (and, on POSIX, the folder after it); on any
    error the temporary file is removed and an existing ``path`` is left untouched.

    Args:
        path: destination file; its folder must exist.
        binary: open in binary mode instead of UTF-8 text with ``\\n`` line ends.

    Yields:
        The open temporary file.

    Example:
        >>> with atomic_write("results.csv") as file:  # doctest: +SKIP
        ...     file.write("scene_id,im_id,obj_id,score,R,t,time\\n")
    """
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with (
            open(temporary, "xb")
            if binary
            else open(temporary, "x", encoding="utf-8", newline="\n") as handle
        ):
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    if os.name == "posix":  # make the rename itself durable
        folder = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(folder)
        finally:
            os.close(folder)


def check_writable_folder(path: str | os.PathLike[str]) -> None:
    """Raise `FileProblem` unless ``path`` is a folder files may be created in."""
    path = Path(path)
    if not path.is_dir():
        raise FileProblem(path, "missing folder" if not path.exists() else "not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        raise FileProblem(path, "folder is not writable")
