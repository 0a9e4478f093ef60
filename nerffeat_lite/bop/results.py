"""BOP results files: one CSV row per pose estimate, written atomically and read back checked.

Format (BOP challenge)::

    scene_id,im_id,obj_id,score,R,t,time
    1,0,5,0.93,r11 r12 r13 r21 r22 r23 r31 r32 r33,tx ty tz,0.035

``R`` is the model-to-camera rotation (row-major), ``t`` the translation in mm, ``time`` the
seconds spent on the whole image (the same for every estimate of an image), or -1 if unknown.
Floats are written with ``repr``, the shortest text that reads back to the same float, so a write
and read round trip is exact.
"""

from __future__ import annotations

import operator
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from .errors import BopError
from .fields import check_rotation

__all__ = ["HEADER", "PoseEstimate", "read_results_csv", "write_results_csv"]

#: The first line of every BOP results file.
HEADER = "scene_id,im_id,obj_id,score,R,t,time"

_COLUMNS = HEADER.split(",")


@dataclass(frozen=True, eq=False)
class PoseEstimate:
    """One estimated pose of one object in one image.

    Shapes are checked and values converted on construction (ids to int, floats to float,
    ``R`` and ``t`` to read-only float64 copies); finiteness is checked when the estimate is
    written. Equality is identity.

    Attributes:
        scene_id: Scene id.
        im_id: Image id within the scene.
        obj_id: Object id.
        score: Confidence, higher is better (e.g. the PnP inlier count).
        R: (3, 3) float64 model-to-camera rotation.
        t: (3,) float64 model-to-camera translation, mm.
        time: Seconds spent on the image, or -1 when unknown.

    Raises:
        TypeError: If an id is not an integer.
        ValueError: If ``R`` is not (3, 3) or ``t`` not (3,).
    """

    scene_id: int
    im_id: int
    obj_id: int
    score: float
    R: np.ndarray
    t: np.ndarray
    time: float = -1.0

    def __post_init__(self) -> None:
        for name in ("scene_id", "im_id", "obj_id"):
            object.__setattr__(self, name, operator.index(getattr(self, name)))
        for name in ("score", "time"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name, shape in (("R", (3, 3)), ("t", (3,))):
            array = np.array(getattr(self, name), dtype=np.float64)
            if array.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)


def _check(path: Path, where: str, estimate: PoseEstimate) -> None:
    """Raise ``BopError(path, "<where>: ...")`` unless ``estimate`` may be written to BOP."""
    for name in ("scene_id", "im_id", "obj_id"):
        if getattr(estimate, name) < 0:
            raise BopError(path, f"{where}: {name} must be non-negative")
    for name in ("score", "R", "t", "time"):
        if not np.isfinite(getattr(estimate, name)).all():
            raise BopError(path, f"{where}: {name} has non-finite values")
    if estimate.time < 0 and estimate.time != -1:
        raise BopError(path, f"{where}: time must be -1 or non-negative, got {estimate.time!r}")
    check_rotation(path, estimate.R, f"{where}: R")


def _check_times(
    path: Path, where: str, estimate: PoseEstimate, times: dict[tuple[int, int], float]
) -> None:
    """Raise BopError unless ``estimate`` has the time of earlier estimates of its image."""
    image = (estimate.scene_id, estimate.im_id)
    if times.setdefault(image, estimate.time) != estimate.time:
        raise BopError(
            path,
            f"{where}: time {estimate.time!r} differs from {times[image]!r} of another estimate "
            f"of scene {image[0]}, image {image[1]}",
        )


def _format(estimate: PoseEstimate) -> str:
    """One CSV row; floats as ``repr`` (shortest exact text)."""
    R = " ".join(repr(float(v)) for v in estimate.R.ravel())
    t = " ".join(repr(float(v)) for v in estimate.t)
    return (
        f"{estimate.scene_id},{estimate.im_id},{estimate.obj_id},{estimate.score!r},"
        f"{R},{t},{estimate.time!r}"
    )


def write_results_csv(path: str | os.PathLike[str], estimates: Iterable[PoseEstimate]) -> None:
    """Write estimates as a BOP results CSV, atomically.

    Every estimate is checked first, the rows go to a temporary file in the same folder, which
    then replaces ``path`` (``os.replace``). On any error ``path`` is left as it was (absent, or
    the old file) and no temporary file remains.

    Args:
        path: The CSV file to write; its folder must exist.
        estimates: The estimates, written in the given order.

    Raises:
        BopError: If an estimate has a negative id, non-finite values, a time that is neither -1
            nor non-negative or differs between estimates of one image, or an ``R`` that is not a
            rotation; or if the folder does not exist.
        TypeError: If an item is not a :class:`PoseEstimate`.
    """
    path = Path(path)
    rows = [HEADER]
    times: dict[tuple[int, int], float] = {}
    for index, estimate in enumerate(estimates):
        if not isinstance(estimate, PoseEstimate):
            raise TypeError(f"estimates must be PoseEstimate, got {type(estimate).__name__}")
        where = f"estimate {index} (scene {estimate.scene_id}, image {estimate.im_id})"
        _check(path, where, estimate)
        _check_times(path, where, estimate, times)
        rows.append(_format(estimate))
    if not path.parent.is_dir():
        raise BopError(path.parent, "missing folder")
    with atomic_write(path) as file:
        file.write("\n".join(rows) + "\n")


def _numbers(path: Path, where: str, name: str, text: str, n: int) -> list[float]:
    """Parse ``n`` space-separated finite floats of column ``name``."""
    parts = text.split()
    if len(parts) != n:
        raise BopError(path, f"{where}: {name} must have {n} numbers, got {len(parts)}")
    try:
        values = [float(part) for part in parts]
    except ValueError as err:
        raise BopError(path, f"{where}: {name} has a value that is not a number ({err})") from err
    if not np.isfinite(values).all():
        raise BopError(path, f"{where}: {name} has non-finite values")
    return values


def _parse(path: Path, where: str, line: str) -> PoseEstimate:
    """Parse and check one data row."""
    cells = [cell.strip() for cell in line.split(",")]
    if len(cells) != len(_COLUMNS):
        raise BopError(path, f"{where}: expected {len(_COLUMNS)} fields, got {len(cells)}")
    ids = []
    for name, cell in zip(_COLUMNS[:3], cells[:3], strict=True):
        if not (cell.isascii() and cell.isdigit()):
            raise BopError(path, f"{where}: {name} must be a non-negative integer, got {cell!r}")
        ids.append(int(cell))
    (score,) = _numbers(path, where, "score", cells[3], 1)
    R = _numbers(path, where, "R", cells[4], 9)
    t = _numbers(path, where, "t", cells[5], 3)
    (time,) = _numbers(path, where, "time", cells[6], 1)
    estimate = PoseEstimate(*ids, score, np.reshape(R, (3, 3)), np.asarray(t), time)
    _check(path, where, estimate)
    return estimate


def read_results_csv(path: str | os.PathLike[str]) -> list[PoseEstimate]:
    """Read and check a BOP results CSV.

    Blank lines are skipped; spaces around fields are allowed.

    Args:
        path: The CSV file.

    Returns:
        The estimates in file order.

    Raises:
        BopError: Naming the file and line: a missing file or header, a wrong header, a row
            without 7 fields, ids that are not non-negative integers, R without 9 or t without
            3 numbers, non-finite values, a time that is neither -1 nor non-negative or differs
            within an image, or an R that is not a rotation.
    """
    path = Path(path)
    if not path.is_file():
        raise BopError(path, "missing file")
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except UnicodeDecodeError as err:
        raise BopError(path, f"not UTF-8 text (byte {err.start})") from err
    if not lines or [cell.strip() for cell in lines[0].split(",")] != _COLUMNS:
        found = lines[0][:80] if lines else ""
        raise BopError(path, f"line 1: header must be {HEADER!r}, got {found!r}")
    estimates = []
    times: dict[tuple[int, int], float] = {}
    for number, line in enumerate(lines[1:], start=2):
        if line.strip():
            where = f"line {number}"
            estimate = _parse(path, where, line)
            _check_times(path, where, estimate, times)
            estimates.append(estimate)
    return estimates
