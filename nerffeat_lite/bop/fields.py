"""Checked conversion of values parsed from BOP JSON files into ids, numbers and matrices.

Every function takes the file the value came from and a description of the value (``what``, e.g.
``"cam_K of image 12"``), so that a problem is reported as ``BopError(file, "<what> ...")``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .errors import BopError

__all__ = [
    "ROTATION_TOLERANCE",
    "camera_matrix",
    "check_rotation",
    "entry",
    "id_key",
    "integer",
    "mapping",
    "number",
    "numbers",
    "rotation",
    "sequence",
]

#: Largest accepted ``|det R - 1|`` and ``max |R R^T - I|``: real datasets round their rotations.
ROTATION_TOLERANCE = 1e-3

_MAX_CONDITION = 1e12


def mapping(path: Path, value: Any, what: str) -> dict[str, Any]:
    """Return ``value`` if it is a JSON object, else raise ``BopError(path, ...)``."""
    if not isinstance(value, dict):
        raise BopError(path, f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def sequence(path: Path, value: Any, what: str) -> list[Any]:
    """Return ``value`` if it is a JSON array, else raise ``BopError(path, ...)``."""
    if not isinstance(value, list):
        raise BopError(path, f"{what} must be a JSON array, got {type(value).__name__}")
    return value


def entry(path: Path, obj: dict[str, Any], key: str, what: str) -> Any:
    """Return ``obj[key]``, raising ``BopError(path, "<what> has no '<key>'")`` if it is absent."""
    if key not in obj:
        raise BopError(path, f"{what} has no '{key}'")
    return obj[key]


def id_key(path: Path, key: str, what: str) -> int:
    """Parse a stringified non-negative integer key such as ``"12"`` (BOP image and object ids).

    Args:
        path: The JSON file.
        key: The key as written in the file.
        what: The kind of id, e.g. ``"image id"``.

    Returns:
        The id.
    """
    if not (key.isascii() and key.isdigit()):
        raise BopError(path, f"{what} {key!r} is not a non-negative integer")
    return int(key)


def integer(path: Path, value: Any, what: str) -> int:
    """Return ``value`` if it is a JSON integer (not a bool or a float), else raise ``BopError``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise BopError(path, f"{what} must be an integer, got {value!r}")
    return value


def number(path: Path, value: Any, what: str) -> float:
    """Return ``value`` as a finite float, else raise ``BopError`` (bools are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BopError(path, f"{what} must be a number, got {value!r}")
    try:
        result = float(value)
    except OverflowError:
        result = float("inf")
    if not np.isfinite(result):
        raise BopError(path, f"{what} is not finite ({value!r})")
    return result


def numbers(path: Path, value: Any, n: int, what: str) -> np.ndarray:
    """Parse a JSON array of exactly ``n`` finite numbers.

    Args:
        path: The JSON file.
        value: The parsed value.
        n: The required length.
        what: Description for messages, e.g. ``"cam_t_m2c of image 3, instance 0"``.

    Returns:
        (n,) float64 array.
    """
    values = sequence(path, value, what)
    if len(values) != n:
        raise BopError(path, f"{what} must have {n} numbers, got {len(values)}")
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in values):
        raise BopError(path, f"{what} must contain only numbers")
    try:
        array = np.asarray(values, dtype=np.float64)
    except OverflowError:
        array = np.full(n, np.inf)
    if not np.isfinite(array).all():
        raise BopError(path, f"{what} has non-finite values")
    return array


def camera_matrix(path: Path, value: Any, what: str) -> np.ndarray:
    """Parse a row-major pinhole intrinsic matrix ``[fx 0 cx; 0 fy cy; 0 0 1]`` (pixels).

    Args:
        path: The JSON file.
        value: A JSON array of 9 numbers.
        what: Description for messages, e.g. ``"cam_K of image 12"``.

    Returns:
        (3, 3) float64 matrix.

    Raises:
        BopError: If it is not 9 finite numbers, is singular (condition number above 1e12), has
            non-positive focal lengths or its last row is not ``0 0 1``.
    """
    K = numbers(path, value, 9, what).reshape(3, 3)
    if np.linalg.cond(K) > _MAX_CONDITION:
        raise BopError(path, f"{what} is singular")
    if not np.allclose(K[2], [0.0, 0.0, 1.0], rtol=0.0, atol=1e-9):
        raise BopError(path, f"{what} must have the last row 0 0 1, got {K[2].tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise BopError(path, f"{what} must have positive focal lengths")
    return K


def check_rotation(path: Path, R: np.ndarray, what: str) -> None:
    """Raise ``BopError`` unless the finite (3, 3) matrix ``R`` is a rotation.

    Args:
        path: The file ``R`` came from.
        R: (3, 3) float64 matrix.
        what: Description for messages, e.g. ``"cam_R_m2c of image 3, instance 0"``.

    Raises:
        BopError: If ``|det R - 1|`` or any entry of ``R R^T - I`` exceeds
            :data:`ROTATION_TOLERANCE`.
    """
    det = float(np.linalg.det(R))
    off = float(np.abs(R @ R.T - np.eye(3)).max())
    if abs(det - 1.0) > ROTATION_TOLERANCE or off > ROTATION_TOLERANCE:
        raise BopError(path, f"{what} is not a rotation (det {det:.6g}, max |R R^T - I| {off:.3g})")


def rotation(path: Path, value: Any, what: str) -> np.ndarray:
    """Parse a row-major 3x3 rotation matrix.

    Args:
        path: The JSON file.
        value: A JSON array of 9 numbers.
        what: Description for messages, e.g. ``"cam_R_m2c of image 3, instance 0"``.

    Returns:
        (3, 3) float64 matrix, as written (not re-orthonormalised).

    Raises:
        BopError: If it is not 9 finite numbers or not a rotation (:func:`check_rotation`).
    """
    R = numbers(path, value, 9, what).reshape(3, 3)
    check_rotation(path, R, what)
    return R
