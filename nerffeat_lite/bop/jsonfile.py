"""Reading one JSON file of a BOP dataset, with one-line errors naming the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import BopError

__all__ = ["read_json"]


def read_json(path: Path) -> Any:
    """Parse a JSON file.

    Args:
        path: The file, e.g. ``<scene>/scene_camera.json``.

    Returns:
        The parsed value (dicts, lists, numbers, strings).

    Raises:
        BopError: If the file is missing, unreadable, not UTF-8 or not valid JSON (with the line
            and column of the first error).
    """
    if not path.is_file():
        raise BopError(path, "missing file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise BopError(path, f"not UTF-8 text (byte {err.start})") from err
    except OSError as err:
        raise BopError(path, f"cannot read file ({err.strerror})") from err
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise BopError(
            path, f"malformed JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from err
