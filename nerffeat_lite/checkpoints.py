"""Checkpoints: tensors and plain values saved atomically, loaded safely, with one error type.

A checkpoint file is ``torch.save({"format": FORMAT, "payload": payload})``. The payload may hold
tensors, ``None``, bools, ints, floats, strings, and lists, tuples and dicts (str or int keys) of
them, so it loads with ``torch.load(weights_only=True)``: no code runs when reading a file.
Types are checked exactly when saving: a ``numpy.float64`` (a float subclass that such a load
refuses) is rejected then, not when the checkpoint is read back.
Saving writes a temporary file in the target's folder, syncs it to disk and renames it over the
target, so a reader sees the old file or the new one, never half of one.

Example:
    >>> path = cached_artifact_path("stage1", "3f2a9c0d1e4b")  # doctest: +SKIP
    >>> save_checkpoint(path, {"step": 500, "weights": model.state_dict()})  # doctest: +SKIP
    >>> load_checkpoint(path)["step"]  # doctest: +SKIP
    500
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

from nerffeat_lite.atomic import atomic_write
from nerffeat_lite.cache import cache_root
from nerffeat_lite.errors import FileProblem

__all__ = [
    "FORMAT",
    "CheckpointError",
    "cached_artifact_path",
    "load_checkpoint",
    "rebuilding",
    "save_checkpoint",
]

#: The format tag written into every checkpoint; files without it are rejected.
FORMAT = "nerffeat-lite/1"

# Exact types: subclasses such as numpy.float64 (a float) would not load with weights_only.
_SCALARS = (type(None), bool, int, float, str)
_SEQUENCES = (list, tuple)
_MAPPINGS = (dict, OrderedDict)  # module state_dicts are OrderedDicts


class CheckpointError(FileProblem):
    """A checkpoint that cannot be written or read, reported as ``"<path>: <problem>"``.

    The message is always one line (line breaks in ``problem`` become spaces), so a command line
    tool can print it as is.

    Args:
        path: The checkpoint file.
        problem: What is wrong, in words.

    Attributes:
        path: The checkpoint file, as given.
        problem: The problem on one line.

    Example:
        >>> str(CheckpointError("runs/a/stage1.pt", "missing file"))
        'runs/a/stage1.pt: missing file'
    """


def _unsupported(value: object, where: str) -> str | None:
    """Describe the first value under ``where`` that a checkpoint cannot hold, or None."""
    if isinstance(value, torch.Tensor) or type(value) in _SCALARS:
        return None
    if type(value) in _SEQUENCES:
        for index, item in enumerate(value):
            problem = _unsupported(item, f"{where}[{index}]")
            if problem:
                return problem
        return None
    if type(value) in _MAPPINGS:
        for key, item in value.items():
            if type(key) not in (str, int):
                return f"{where} has a key {key!r} of type {type(key).__name__} (use str or int)"
            problem = _unsupported(item, f"{where}[{key!r}]")
            if problem:
                return problem
        return None
    return (
        f"{where} is a {type(value).__module__}.{type(value).__qualname__}; checkpoints hold "
        f"tensors, None, bool, int, float, str and lists, tuples and dicts of them"
    )


def save_checkpoint(path: str | os.PathLike[str], payload: dict) -> Path:
    """Write ``payload`` to ``path`` atomically (parent folders are created).

    Args:
        path: The checkpoint file (conventionally ``.pt``). An existing file is replaced.
        payload: A dict of tensors and plain values (see the module docstring).

    Returns:
        ``path`` as a ``Path``.

    Raises:
        CheckpointError: If ``payload`` is not a dict or holds a value of another type (e.g. a
            numpy array: convert it with ``torch.from_numpy`` or ``.tolist()``). Nothing is
            written then. Errors while writing (e.g. a full disk) propagate unchanged; the
            temporary file is removed and an existing checkpoint at ``path`` is left intact.
    """
    path = Path(path)
    if type(payload) not in _MAPPINGS:
        raise CheckpointError(path, f"payload must be a dict, got {type(payload).__name__}")
    problem = _unsupported(payload, "payload")
    if problem:
        raise CheckpointError(path, problem)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, binary=True) as handle:
        torch.save({"format": FORMAT, "payload": payload}, handle)
    return path


def load_checkpoint(path: str | os.PathLike[str]) -> dict:
    """Read a checkpoint written by :func:`save_checkpoint`; tensors come back on the CPU.

    Args:
        path: The checkpoint file.

    Returns:
        The payload dict.

    Raises:
        CheckpointError: If the file is missing, unreadable, truncated or corrupt, holds objects
            other than tensors and plain values, or is a torch file but not a checkpoint of this
            format.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "missing file" if not path.exists() else "not a file")
    try:
        data = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as err:  # torch raises RuntimeError, EOFError, UnpicklingError, ...
        first_line = (str(err).strip().splitlines() or [""])[0][:200]
        raise CheckpointError(
            path,
            f"cannot read checkpoint (truncated, corrupt or not a safe torch file: "
            f"{type(err).__name__}: {first_line})",
        ) from err
    if not isinstance(data, dict) or "format" not in data:
        raise CheckpointError(path, "not a nerffeat-lite checkpoint (no 'format' entry)")
    if data["format"] != FORMAT:
        raise CheckpointError(
            path, f"unsupported checkpoint format {data['format']!r} (this code reads {FORMAT!r})"
        )
    if not isinstance(data.get("payload"), dict):
        raise CheckpointError(path, "checkpoint has no payload dict")
    return data["payload"]


@contextmanager
def rebuilding(path: str | os.PathLike[str]) -> Iterator[None]:
    """Report a payload that does not rebuild its model as a `CheckpointError` naming the file.

    A checkpoint that reads but was written by another version of the models (another layout of
    a parameter, a renamed setting, a missing entry) fails inside ``load_state_dict``, a config
    constructor or a dict lookup; inside this block such an error becomes one line naming the
    file, for example::

        with rebuilding(path):
            field.load_state_dict(payload["field_state"])

    Raises:
        CheckpointError: for a KeyError, TypeError, ValueError or RuntimeError raised in the block.
    """
    try:
        yield
    except CheckpointError:
        raise
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        detail = " ".join(str(err).split())[:300]  # load_state_dict puts the shapes on line 2
        raise CheckpointError(
            path,
            f"does not fit this version's models (written by another version?): "
            f"{type(err).__name__}: {detail}",
        ) from err


def cached_artifact_path(kind: str, key: str) -> Path:
    """Where the cache keeps an artifact: ``cache_root() / kind / f"{key}.pt"``.

    Args:
        kind: Artifact family, e.g. ``"stage1"``: one folder name (no separators).
        key: Cache key, e.g. from :func:`nerffeat_lite.cache.cache_key`: one file stem.

    Returns:
        The path (its folder is created by :func:`save_checkpoint`).
    """
    separators = {"/", os.sep, os.altsep} - {None}
    for name, value in (("kind", kind), ("key", key)):
        if (
            not isinstance(value, str)
            or value in ("", ".", "..")
            or any(separator in value for separator in separators)
        ):
            raise ValueError(f"{name} must be a plain, non-empty name, got {value!r}")
    return cache_root() / kind / f"{key}.pt"
