"""Stage-2 checkpoints and cache: the same rules as stage 1 (`nerffeat_lite.stage1.artifacts`).

A cached stage-2 model's key hashes the stage-1 cache key it was trained on (dataset, object,
stage-1 configuration, seed, code version), the stage-2 configuration, the seed and the code version
of this module (stage 2 and everything it imports).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from nerffeat_lite.cache import code_version
from nerffeat_lite.checkpoints import (
    CheckpointError,
    cached_artifact_path,
    load_checkpoint,
    rebuilding,
    save_checkpoint,
)
from nerffeat_lite.fields.siren import SirenField
from nerffeat_lite.settings import from_plain, to_plain
from nerffeat_lite.stage1.artifacts import load_stage1, save_stage1, stage1_cache_path, stage1_model
from nerffeat_lite.stage1.train import Stage1Config, Stage1Model
from nerffeat_lite.stage2.config import Stage2Config
from nerffeat_lite.stage2.train import Stage2Model, fit_stage2
from nerffeat_lite.stage2.unet import UNet, runnable_dtype
from nerffeat_lite.views import load_views

__all__ = ["load_stage2", "save_stage2", "stage2_cache_path", "stage2_model"]


def _written_config(config: dict, cnn_config: dict) -> Stage2Config:
    """The settings of a checkpoint; the U-Net options its settings lack (written before the
    options existed) are the ones its network was built with."""
    unet = {"norm": cnn_config["norm"], "upsample": cnn_config["upsample"], **config["unet"]}
    return from_plain(Stage2Config, {**config, "unet": unet}, "stage-2 settings")


def save_stage2(model: Stage2Model, path: str | Path, stage1_path: str | Path) -> None:
    """Write a stage-2 model atomically; ``stage1_path`` is where its stage-1 model is saved
    (written there too if missing), so the pair always loads together."""
    stage1_path = Path(stage1_path)
    if not stage1_path.exists():
        save_stage1(model.stage1, stage1_path)
    save_checkpoint(
        path,
        {
            "kind": "stage2",
            "stage1_path": str(stage1_path.resolve()),
            "config": to_plain(model.config),
            "feature_field_config": model.feature_field.config(),
            "feature_field_state": model.feature_field.state_dict(),
            "cnn_config": model.cnn.config(),
            "cnn_state": model.cnn.state_dict(),
            "history": model.history,
        },
    )


def load_stage2(path: str | Path, stage1: Stage1Model | None = None) -> Stage2Model:
    """Read a model written by `save_stage2` (``torch.load(weights_only=True)``).

    Args:
        path: the stage-2 checkpoint.
        stage1: its stage-1 model if already loaded; otherwise read from the recorded path.

    Raises:
        CheckpointError: for a missing, corrupted or foreign file, or one whose weights do not
            fit this version's networks.
    """
    payload = load_checkpoint(path)
    if payload.get("kind") != "stage2":
        raise CheckpointError(path, "not a stage-2 checkpoint")
    stage1 = stage1 if stage1 is not None else load_stage1(payload["stage1_path"])
    with rebuilding(path):
        cnn_config = dict(payload["cnn_config"])
        cnn_config.setdefault("norm", "group")  # written before the option: GroupNorm
        cnn_config.setdefault("upsample", "bilinear")  # likewise
        config = _written_config(payload["config"], cnn_config)
        feature_field = SirenField(**payload["feature_field_config"])
        feature_field.load_state_dict(payload["feature_field_state"])
        cnn_config["compute_dtype"] = runnable_dtype(cnn_config.get("compute_dtype", "float32"))
        cnn = UNet(**cnn_config)
        cnn.load_state_dict(payload["cnn_state"])
        history = payload["history"]
    return Stage2Model(stage1, feature_field.eval(), cnn.eval(), config, history)


def stage2_cache_path(
    root: str | Path, obj_id: int, stage1: Stage1Config, config: Stage2Config, seed: int
) -> Path:
    """Where the stage-2 model for this stage-1 model, configuration and seed is cached."""
    payload = json.dumps(
        {
            "stage1": stage1_cache_path(root, obj_id, stage1, seed).stem,
            "config": to_plain(config),
            "seed": seed,
            "code": code_version(__name__),
        },
        sort_keys=True,
    )
    return cached_artifact_path("stage2", hashlib.sha256(payload.encode()).hexdigest()[:16])


def stage2_model(
    root: str | Path,
    obj_id: int,
    stage1: Stage1Config,
    config: Stage2Config,
    seed: int = 0,
    progress: bool = True,
) -> tuple[Stage2Model, bool]:
    """The stage-2 model for this dataset, object, configurations and seed: cached or trained
    (fitting stage 1 first if it is not cached either).

    Returns:
        ``(model, from_cache)``.
    """
    path = stage2_cache_path(root, obj_id, stage1, config, seed)
    first, _ = stage1_model(root, obj_id, stage1, seed=seed, progress=progress)
    if path.exists():
        return load_stage2(path, stage1=first), True
    views = load_views(root, obj_id, config.crop_size, segment=False)
    model = fit_stage2(first, views, config, seed=seed, progress=progress)
    save_stage2(model, path, stage1_cache_path(root, obj_id, stage1, seed))
    return model, False
