"""Stage-1 checkpoints and the cache that lets every notebook load or rebuild stage 1 on its own.

A cached model's key hashes the dataset (path, fingerprint of the train split), the object, the
configuration, the seed and the code version of the package, so a changed setting, dataset or code
never silently reuses a stale model.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

from nerffeat_lite.cache import code_version, dataset_fingerprint
from nerffeat_lite.checkpoints import (
    CheckpointError,
    cached_artifact_path,
    load_checkpoint,
    rebuilding,
    save_checkpoint,
)
from nerffeat_lite.geometry.bounds import Bounds
from nerffeat_lite.stage1.train import FIELD_CLASSES, Stage1Config, Stage1Model, fit_stage1
from nerffeat_lite.views import load_views

__all__ = ["load_stage1", "save_stage1", "stage1_cache_path", "stage1_model"]


def save_stage1(model: Stage1Model, path: str | Path) -> None:
    """Write a stage-1 model atomically (field weights, bounds, anchor, config, history)."""
    save_checkpoint(
        path,
        {
            "kind": "stage1",
            "config": dataclasses.asdict(model.config),
            "field_config": model.field.config(),
            "field_state": model.field.state_dict(),
            "bounds": model.bounds.to_dict(),
            "anchor": model.anchor,
            "history": model.history,
        },
    )


def load_stage1(path: str | Path) -> Stage1Model:
    """Read a model written by `save_stage1` (``torch.load(weights_only=True)``).

    Raises:
        CheckpointError: for a missing, corrupted or foreign file, or one whose weights do not
            fit this version's field.
    """
    payload = load_checkpoint(path)
    if payload.get("kind") != "stage1":
        raise CheckpointError(path, "not a stage-1 checkpoint")
    with rebuilding(path):
        config = Stage1Config(**payload["config"])
        field = FIELD_CLASSES[config.field](**payload["field_config"])
        field.load_state_dict(payload["field_state"])
        model = Stage1Model(
            field=field.eval(),
            bounds=Bounds.from_dict(payload["bounds"]),
            anchor=payload["anchor"],
            config=config,
            history=payload["history"],
        )
    return model


def stage1_cache_path(root: str | Path, obj_id: int, config: Stage1Config, seed: int) -> Path:
    """Where the stage-1 model of this dataset, object, configuration, seed and code is cached."""
    payload = json.dumps(
        {
            "root": str(Path(root).resolve()),
            "data": dataset_fingerprint(root, "train"),
            "obj_id": obj_id,
            "config": dataclasses.asdict(config),
            "seed": seed,
            "code": code_version(__name__),
        },
        sort_keys=True,
    )
    return cached_artifact_path("stage1", hashlib.sha256(payload.encode()).hexdigest()[:16])


def stage1_model(
    root: str | Path, obj_id: int, config: Stage1Config, seed: int = 0, progress: bool = True
) -> tuple[Stage1Model, bool]:
    """The stage-1 model for this dataset, object, configuration and seed: cached or fitted.

    Returns:
        ``(model, from_cache)``.
    """
    path = stage1_cache_path(root, obj_id, config, seed)
    if path.exists():
        return load_stage1(path), True
    views = load_views(root, obj_id, config.crop_size)
    model = fit_stage1(views, config, seed=seed, progress=progress)
    save_stage1(model, path)
    return model, False
