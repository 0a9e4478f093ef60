"""The object models of a BOP dataset (``models/``): sizes, symmetries and CAD points.

Evaluation only: fitting and prediction must never call anything here. NeRF-Feat learns without a
CAD model; the models folder is read by the metrics alone (ADD, ADD-S, MSSD, MSPD).
"""

from __future__ import annotations

import operator
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from . import fields
from .errors import BopError
from .jsonfile import read_json

__all__ = ["ModelInfo", "load_model_points", "load_models_info"]


@dataclass(frozen=True, eq=False)
class ModelInfo:
    """One entry of ``models/models_info.json``. Evaluation only.

    Attributes:
        diameter: Largest distance between two model points, mm.
        symmetries_discrete: (n, 4, 4) float64 model-to-model transforms that leave the object's
            appearance unchanged, translation in mm; n = 0 when there are none.
        symmetries_continuous: One ``(axis, offset)`` per continuous symmetry: a rotation by any
            angle about the line through ``offset`` (3,) mm along the unit vector ``axis`` (3,).
    """

    diameter: float
    symmetries_discrete: np.ndarray
    symmetries_continuous: list[tuple[np.ndarray, np.ndarray]]


def _discrete(path: Path, value: object, what: str) -> np.ndarray:
    """Parse ``symmetries_discrete``: a list of row-major 4x4 rigid transforms (16 numbers)."""
    transforms = []
    for i, item in enumerate(fields.sequence(path, value, what)):
        T = fields.numbers(path, item, 16, f"{what}[{i}]").reshape(4, 4)
        if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], rtol=0.0, atol=1e-9):
            raise BopError(path, f"{what}[{i}] must have the last row 0 0 0 1")
        fields.check_rotation(path, T[:3, :3], f"rotation of {what}[{i}]")
        transforms.append(T)
    return np.asarray(transforms, dtype=np.float64).reshape(-1, 4, 4)


def _continuous(path: Path, value: object, what: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Parse ``symmetries_continuous``: a list of ``{"axis": [3], "offset": [3] mm}``."""
    result = []
    for i, item in enumerate(fields.sequence(path, value, what)):
        name = f"{what}[{i}]"
        item = fields.mapping(path, item, name)
        axis = fields.numbers(path, fields.entry(path, item, "axis", name), 3, f"axis of {name}")
        offset = fields.numbers(
            path, fields.entry(path, item, "offset", name), 3, f"offset of {name}"
        )
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise BopError(path, f"axis of {name} is zero")
        result.append((axis / norm, offset))
    return result


def load_models_info(root: str | os.PathLike[str]) -> dict[int, ModelInfo]:
    """Read ``<root>/models/models_info.json``. Evaluation only (never for fitting or prediction).

    Args:
        root: The dataset folder (the one holding ``models/``).

    Returns:
        Object id -> :class:`ModelInfo`, sorted by id.

    Raises:
        BopError: If the file is missing or malformed: non-integer keys, a missing or non-positive
            diameter, symmetries of the wrong length or not rigid.
    """
    path = Path(root) / "models" / "models_info.json"
    data = fields.mapping(path, read_json(path), "the file")
    infos = {}
    for key, value in data.items():
        obj_id = fields.id_key(path, key, "object id")
        what = f"object {obj_id}"
        value = fields.mapping(path, value, what)
        diameter = fields.number(
            path, fields.entry(path, value, "diameter", what), f"diameter of {what}"
        )
        if diameter <= 0:
            raise BopError(path, f"diameter of {what} must be positive, got {diameter}")
        discrete = _discrete(
            path, value.get("symmetries_discrete", []), f"symmetries_discrete of {what}"
        )
        continuous = _continuous(
            path, value.get("symmetries_continuous", []), f"symmetries_continuous of {what}"
        )
        discrete.setflags(write=False)
        infos[obj_id] = ModelInfo(diameter, discrete, continuous)
    return dict(sorted(infos.items()))


def load_model_points(root: str | os.PathLike[str], obj_id: int) -> np.ndarray:
    """Read the vertices of ``<root>/models/obj_{obj_id:06d}.ply``. Evaluation only.

    Fitting and prediction must never call this: the method uses no CAD model.

    Args:
        root: The dataset folder (the one holding ``models/``).
        obj_id: The object id.

    Returns:
        (N, 3) float64 vertices in the model frame, mm, in file order.

    Raises:
        BopError: If the file is missing, cannot be parsed, or has no or non-finite vertices.
    """
    path = Path(root) / "models" / f"obj_{operator.index(obj_id):06d}.ply"
    if not path.is_file():
        raise BopError(path, "missing file")
    try:
        geometry = trimesh.load(path, process=False)
    except Exception as err:  # trimesh raises many types for unparsable files
        raise BopError(path, f"cannot parse PLY ({type(err).__name__}: {err})") from err
    vertices = getattr(geometry, "vertices", None)
    if vertices is None:
        raise BopError(path, f"expected a mesh or point cloud, got {type(geometry).__name__}")
    points = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise BopError(path, "model has no vertices")
    if not np.isfinite(points).all():
        raise BopError(path, "model has non-finite vertices")
    return points
