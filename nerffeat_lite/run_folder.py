"""The run folder: a fitted object on disk (``stage1.pt``, ``stage2.pt``, ``cloud.pt``,
``run.json``).

``run.json`` is written last, so a folder without it is not a run; it records the object, the
inference settings and a description of the fit. Folders can move: the stage-2 checkpoint is
loaded with the folder's own stage 1.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import torch

from nerffeat_lite.atomic import atomic_write, check_writable_folder
from nerffeat_lite.bop import fields as bop_fields
from nerffeat_lite.bop.jsonfile import read_json
from nerffeat_lite.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from nerffeat_lite.errors import FileProblem
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.settings import from_plain, to_plain
from nerffeat_lite.stage1.artifacts import load_stage1, save_stage1
from nerffeat_lite.stage2.artifacts import load_stage2, save_stage2
from nerffeat_lite.stage2.train import Stage2Model

__all__ = ["RUN_FILES", "RUN_FORMAT", "check_run_target", "read_run_folder", "write_run_folder"]

RUN_FORMAT = "nerffeat-lite-run/2"
"""The ``format`` entry of ``run.json``."""

RUN_FILES = ("stage1.pt", "stage2.pt", "cloud.pt", "run.json")
"""The files of a run folder, in the order they are written (``run.json`` last)."""

_STAGE1, _STAGE2, _CLOUD, _RUN_JSON = RUN_FILES
# The temporary files `atomic_write` leaves behind when a fit is killed while saving.
_TEMPORARY = re.compile(r"^\.(" + "|".join(map(re.escape, RUN_FILES)) + r")\.[0-9a-f]{32}\.tmp$")


def _is_run_file(name: str) -> bool:
    return name in RUN_FILES or _TEMPORARY.match(name) is not None


def check_run_target(folder: str | os.PathLike[str]) -> None:
    """Check that a run may be written to ``folder``: a new or empty folder, or one holding only
    run files (an earlier run, or what an interrupted save left), with a writable ancestor.

    Raises:
        FileProblem: naming the folder and what is wrong with it.
    """
    folder = Path(folder)
    if folder.exists():
        if not folder.is_dir():
            raise FileProblem(folder, "exists and is not a folder")
        foreign = sorted(e.name for e in os.scandir(folder) if not _is_run_file(e.name))
        if foreign:
            raise FileProblem(
                folder,
                f"not empty and not a run folder (it holds {foreign[0]!r}); "
                "choose a new folder or an earlier run's folder",
            )
        check_writable_folder(folder)
        return
    ancestor = folder.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    check_writable_folder(ancestor)


def write_run_folder(
    folder: str | os.PathLike[str],
    model: Stage2Model,
    cloud_points: torch.Tensor,
    inference: InferenceConfig,
    info: dict,
) -> Path:
    """Write a run: the models, the ``(M, 3)`` cloud points (normalised frame) and ``run.json``
    holding ``info`` (with ``obj_id``) and the inference settings. Returns the folder."""
    folder = Path(folder)
    check_run_target(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / _RUN_JSON).unlink(missing_ok=True)  # no run until the new run.json is in place
    save_stage1(model.stage1, folder / _STAGE1)
    save_stage2(model, folder / _STAGE2, folder / _STAGE1)
    save_checkpoint(folder / _CLOUD, {"kind": "cloud", "points": cloud_points.detach()})
    record = {
        **info,
        "format": RUN_FORMAT,
        "stage2_crop_size": model.config.crop_size,
        "inference": to_plain(inference),
    }
    with atomic_write(folder / _RUN_JSON) as file:
        file.write(json.dumps(record, indent=2, default=float) + "\n")
    return folder


def read_run_json(folder: str | os.PathLike[str]) -> dict:
    """Read and check the ``run.json`` of a run folder (``obj_id``, ``seed``, ``inference``...).

    Raises:
        FileProblem: when ``folder`` is not a folder, has no ``run.json`` (not a run), or its
            ``run.json`` is malformed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileProblem(folder, "missing folder" if not folder.exists() else "not a folder")
    path = folder / _RUN_JSON
    if not path.exists():
        raise FileProblem(
            folder, f"not a run folder (no {_RUN_JSON}; it is written last, when a run is complete)"
        )
    info = bop_fields.mapping(path, read_json(path), "the file")
    if info.get("format") != RUN_FORMAT:
        raise FileProblem(
            path,
            f"format must be {RUN_FORMAT!r}, got {info.get('format')!r} (fit the run again)",
        )
    for key in ("obj_id", "seed", "stage2_crop_size"):
        bop_fields.integer(path, bop_fields.entry(path, info, key, "the file"), key)
    try:
        info["inference"] = from_plain(
            InferenceConfig, bop_fields.entry(path, info, "inference", "the file"), "inference"
        )
    except (TypeError, ValueError) as error:
        raise FileProblem(path, str(error)) from None
    return info


def read_run_folder(
    folder: str | os.PathLike[str],
) -> tuple[Stage2Model, torch.Tensor, InferenceConfig, dict]:
    """Load a run folder: ``(stage-2 model, (M, 3) cloud points, inference settings, info)``.

    Raises:
        FileProblem: for a folder that is not a run, or a missing or malformed file in it.
    """
    folder = Path(folder)
    info = read_run_json(folder)
    stage1 = load_stage1(folder / _STAGE1)
    model = load_stage2(folder / _STAGE2, stage1=stage1)
    if model.config.crop_size != info["stage2_crop_size"]:
        raise FileProblem(
            folder / _STAGE2,
            f"crop size {model.config.crop_size} differs from stage2_crop_size "
            f"{info['stage2_crop_size']} of {_RUN_JSON}",
        )
    path = folder / _CLOUD
    payload = load_checkpoint(path)
    points = payload.get("points")
    if (
        payload.get("kind") != "cloud"
        or not isinstance(points, torch.Tensor)
        or points.ndim != 2
        or points.shape[1] != 3
        or points.shape[0] < 4
        or not torch.isfinite(points).all()
    ):
        raise CheckpointError(path, "not a feature-cloud checkpoint (kind 'cloud', points (M, 3))")
    inference = info.pop("inference")
    return model, points.float(), inference, info
