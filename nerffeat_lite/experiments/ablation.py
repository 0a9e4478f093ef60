"""Experiments as table rows: one call trains a configuration of the pipeline and scores it.

An `AblationRow` names what differs from the series' pipeline (object, method, training views,
mask errors, batch size, training length, the U-Net's starting weights, one or two stages);
`run_row` fits stage 1 and stage 2 (or the regression baseline, or the one-stage joint training)
for it, estimates the pose of every test image with RGB and with RGB-D, and returns the recalls.
Results are cached as JSON under the cache root, keyed by the row, the series configuration and
the code version, so that a notebook re-run reads them back and a user can add a row by adding
one line.

`run_rows` runs the missing rows in worker processes (one torch thread each): on a 2-core machine
two one-thread trainings finish sooner than the same trainings one after another with two threads.
A row trained in a worker may differ slightly from the same row trained here with two threads
(threads change float summation order, `nerffeat_lite.stage2.train.train_steps`).

Rows that train on the pipeline's data (all views, ground-truth masks) reuse its cached stage 1,
and the row with no change at all its cached stage 2 (notebooks 03 and 04).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from data_synth import make_object
from nerffeat_lite.atomic import atomic_write
from nerffeat_lite.baselines.one_stage import fit_one_stage
from nerffeat_lite.baselines.regression import RegressionEstimator, fit_regression
from nerffeat_lite.cache import cache_root, code_version, synthetic_dataset
from nerffeat_lite.config import SeriesConfig
from nerffeat_lite.evaluation.pose_scoring import evaluate_depth_correction, evaluate_poses
from nerffeat_lite.evaluation.symmetry_bias import evaluation_consistency
from nerffeat_lite.experiments.mask_errors import MASK_ERRORS, degrade_mask
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.pipeline import fit, fit_views, run_from_model
from nerffeat_lite.stage1.artifacts import stage1_model
from nerffeat_lite.stage1.train import fit_stage1
from nerffeat_lite.stage2.artifacts import stage2_model
from nerffeat_lite.stage2.surface import surface_maps
from nerffeat_lite.views import PosedViews, load_views

__all__ = ["METHODS", "AblationRow", "evenly_spaced", "run_row", "run_rows"]

METHODS = ("nerffeat", "regression")


@dataclass(frozen=True)
class AblationRow:
    """What one experiment changes (None / the defaults: the series' pipeline).

    Attributes:
        object: data_synth object name.
        method: ``"nerffeat"`` (contrastive features) or ``"regression"`` (the NeRF-Pose style
            baseline, `nerffeat_lite.baselines.regression`).
        train_views: number of training views, evenly spaced over the split and always including
            the anchor (the first); None uses all.
        masks: ``"gt"`` or a segmentation error of `nerffeat_lite.experiments.mask_errors`,
            applied to every training mask (stage 1 and stage 2).
        mask_radius: the error's radius in pixels of the full image.
        batch_images: stage-2 images per step; None keeps the profile's.
        steps: stage-2 training steps, NeRF-Feat's or the regression baseline's (a comparison
            gives both the same); None keeps the profile's. A NeRF-Feat row that changes only
            this trains and caches its stage 2 as the pipeline does (`stage2_model`).
        cnn_from: another object whose cached pipeline U-Net starts this row's U-Net
            (`fit_stage2`'s ``initial_cnn``); None starts from random weights, as the pipeline.
        stages: 2 (geometry first, then features with it frozen: the pipeline) or 1 (all
            trained together from scratch, `nerffeat_lite.baselines.one_stage`).
        candidates: inference only, cloud points paired with each pixel
            (`MatchingConfig.candidates`; 1: the paper's naive PnP).
        pnp_iterations: inference only, most RANSAC iterations; None keeps the profile's.
        cloud_symmetry: inference only, whether a symmetry found in the feature cloud is used
            (`SymmetryConfig.search`; False: the paper's pipeline).
    """

    object: str = "gadget"
    method: str = "nerffeat"
    train_views: int | None = None
    masks: str = "gt"
    mask_radius: int = 2
    batch_images: int | None = None
    steps: int | None = None
    cnn_from: str | None = None
    stages: int = 2
    candidates: int = 1
    pnp_iterations: int | None = None
    cloud_symmetry: bool = True

    def __post_init__(self) -> None:
        make_object(self.object)  # raises for an unknown name
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; expected one of {METHODS}")
        if self.masks != "gt" and self.masks not in MASK_ERRORS:
            raise ValueError(f"unknown masks {self.masks!r}; expected 'gt' or one of {MASK_ERRORS}")
        if self.train_views is not None and self.train_views < 2:
            raise ValueError(f"train_views must be >= 2 or None, got {self.train_views}")
        if self.batch_images is not None and self.batch_images < 1:
            raise ValueError(f"batch_images must be >= 1 or None, got {self.batch_images}")
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"steps must be >= 1 or None, got {self.steps}")
        if self.cnn_from is not None:
            make_object(self.cnn_from)  # raises for an unknown name
            if self.cnn_from == self.object or self.method != "nerffeat" or self.stages != 2:
                raise ValueError(
                    f"cnn_from must name another object than {self.object!r} (two-stage "
                    f"NeRF-Feat only), got {self.cnn_from!r}"
                )
        if self.stages not in (1, 2) or (self.stages == 1 and self.method != "nerffeat"):
            raise ValueError(f"stages must be 1 (NeRF-Feat only) or 2, got {self.stages}")
        if self.candidates < 1 or (self.candidates > 1 and self.method != "nerffeat"):
            raise ValueError(f"candidates must be 1, or more for NeRF-Feat, got {self.candidates}")
        if self.pnp_iterations is not None and self.pnp_iterations < 1:
            raise ValueError(f"pnp_iterations must be >= 1 or None, got {self.pnp_iterations}")
        if not isinstance(self.cloud_symmetry, bool):
            raise ValueError(f"cloud_symmetry must be a bool, got {self.cloud_symmetry!r}")

    @property
    def is_pipeline(self) -> bool:
        """Whether this row changes nothing in the series' training (its models are cached)."""
        return (
            self.method == "nerffeat"
            and self.train_views is None
            and self.masks == "gt"
            and self.batch_images is None
            and self.steps is None
            and self.cnn_from is None
            and self.stages == 2
        )

    def label(self) -> str:
        """Short description for tables, e.g. ``"gadget, 12 views, eroded masks"``."""
        parts = [self.object]
        if self.method != "nerffeat":
            parts.append(self.method)
        if self.train_views is not None:
            parts.append(f"{self.train_views} views")
        if self.masks != "gt":
            parts.append(f"{self.masks} masks ({self.mask_radius} px)")
        if self.batch_images is not None:
            parts.append(f"batch {self.batch_images}")
        if self.steps is not None:
            parts.append(f"{self.steps} steps")
        if self.cnn_from is not None:
            parts.append(f"U-Net from the {self.cnn_from}")
        if self.stages == 1:
            parts.append("one stage")
        if self.candidates > 1:
            parts.append(f"{self.candidates} candidates")
        if self.pnp_iterations is not None:
            parts.append(f"{self.pnp_iterations} PnP iterations")
        if not self.cloud_symmetry:
            parts.append("no cloud symmetry")
        return ", ".join(parts)

    def inference(self, config: InferenceConfig) -> InferenceConfig:
        """``config`` with this row's inference settings."""
        pnp = config.pnp
        if self.pnp_iterations is not None:
            pnp = dataclasses.replace(pnp, iterations=self.pnp_iterations)
        symmetry = config.symmetry
        if not self.cloud_symmetry:
            symmetry = dataclasses.replace(symmetry, search=None)
        matching = dataclasses.replace(config.matching, candidates=self.candidates)
        return dataclasses.replace(config, matching=matching, pnp=pnp, symmetry=symmetry)


def evenly_spaced(total: int, count: int) -> list[int]:
    """``count`` indices in ``range(total)`` spread evenly, starting at 0 (the anchor)."""
    if not 1 <= count <= total:
        raise ValueError(f"need 1 <= count <= total, got count {count}, total {total}")
    return sorted({round(k * total / count) for k in range(count)})


def _cache_path(row: AblationRow, config: SeriesConfig) -> Path:
    payload = json.dumps(
        {
            "row": dataclasses.asdict(row),
            # What a row's numbers depend on (not the gates, nor the other rows' settings).
            "config": {
                name: dataclasses.asdict(getattr(config, name))
                for name in ("data", "stage1", "stage2", "inference")
            },
            "seed": config.seed,
            "code": code_version(__name__),
        },
        sort_keys=True,
        default=str,
    )
    return cache_root() / "ablations" / f"{hashlib.sha256(payload.encode()).hexdigest()[:16]}.json"


def _training_views(
    root: Path, obj_id: int, row: AblationRow, crop_size: int, segment: bool, seed: int
) -> PosedViews:
    transform = None
    if row.masks != "gt":

        def transform(mask, im_id):
            return degrade_mask(mask, row.masks, radius=row.mask_radius, seed=seed + im_id)

    views = load_views(root, obj_id, crop_size, segment=segment, mask_transform=transform)
    if row.train_views is not None:
        views = views.subset(evenly_spaced(len(views), min(row.train_views, len(views))))
    return views


def _stage1(row: AblationRow, config: SeriesConfig, root: Path, obj_id: int, progress: bool):
    if _uses_pipeline_data(row):
        return stage1_model(root, obj_id, config.stage1, config.seed, progress)[0]
    views = _training_views(root, obj_id, row, config.stage1.crop_size, True, config.seed)
    return fit_stage1(views, config.stage1, seed=config.seed, progress=progress)


def _train(row: AblationRow, config: SeriesConfig, root: Path, obj_id: int, progress: bool):
    """The row's estimator and its training seconds (``stage1``, ``stage2``)."""
    seed = config.seed
    stage2_config = config.stage2
    if row.batch_images is not None:
        stage2_config = dataclasses.replace(stage2_config, batch_images=row.batch_images)
    if row.steps is not None:
        stage2_config = dataclasses.replace(stage2_config, steps=row.steps)
    settings = dataclasses.replace(config, stage2=stage2_config)
    inference = row.inference(config.inference)
    if row.stages == 1:
        views = _training_views(root, obj_id, row, stage2_config.crop_size, False, seed)
        stage1_views = _training_views(root, obj_id, row, config.stage1.crop_size, True, seed)
        model = fit_one_stage(
            stage1_views, views, config.stage1, stage2_config, seed=seed, progress=progress
        )
        run = run_from_model(model, views, settings, obj_id)
        # One joint run: its time is counted once, as stage 2's.
        seconds = {"stage1": 0.0, "stage2": model.history[-1]["seconds"]}
    elif dataclasses.replace(row, steps=None).is_pipeline:  # the pipeline, maybe longer
        run = fit(root, obj_id, config=settings, seed=seed, progress=progress, cache=True)
        seconds = {
            "stage1": run.model.stage1.history[-1]["seconds"],
            "stage2": run.model.history[-1]["seconds"],
        }
    else:
        views = _training_views(root, obj_id, row, stage2_config.crop_size, False, seed)
        stage1 = _stage1(row, config, root, obj_id, progress)
        if row.method == "regression":
            surfaces = surface_maps(stage1, views, stage2_config.surface_samples)
            model = fit_regression(
                stage1, views, stage2_config, seed=seed, progress=progress, surfaces=surfaces
            )
            seconds = {
                "stage1": stage1.history[-1]["seconds"],
                "stage2": model.history[-1]["seconds"],
            }
            return RegressionEstimator(model, inference), seconds
        run = fit_views(
            views,
            views,
            settings,
            obj_id,
            seed=seed,
            progress=progress,
            stage1=stage1,
            initial_cnn=_source_cnn(row, config, root, progress),
        )
        seconds = {
            "stage1": stage1.history[-1]["seconds"],
            "stage2": run.model.history[-1]["seconds"],
        }
    return dataclasses.replace(run, inference=inference).estimator, seconds


def _source_cnn(row: AblationRow, config: SeriesConfig, root: Path, progress: bool):
    """The U-Net that starts ``row``'s (``row.cnn_from``'s pipeline U-Net), or None."""
    if row.cnn_from is None:
        return None
    obj_id = make_object(row.cnn_from).obj_id
    return stage2_model(root, obj_id, config.stage1, config.stage2, config.seed, progress)[0].cnn


def run_row(row: AblationRow, config: SeriesConfig, progress: bool = True) -> dict:
    """Train and score one row (or read its cached result).

    Args:
        row: the experiment.
        config: the series configuration (profile) it varies.
        progress: show progress bars.

    Returns:
        ``{"row": ..., "label": ..., "seconds": {"stage1", "stage2", "total"}, "poses": {variant:
        {part: summary}}, "consistency": {"identity", "any", "single"}}``: the variants ``rgb``
        (predicted mask), ``rgb_gt_mask`` (the dataset's visible mask) and ``rgbd`` (``rgb``'s
        poses corrected with the sensor depth), parts ``clean``, ``occluded`` and ``all``, each
        `nerffeat_lite.evaluation.recall.summarise`'s dict; ``consistency`` is the mean over the
        clean
        views of `nerffeat_lite.evaluation.symmetry_bias.symmetry_consistency` (RGB).
    """
    path = _cache_path(row, config)
    if path.exists():
        return json.loads(path.read_text())
    root = synthetic_dataset(config.data, progress=progress)
    obj_id = make_object(row.object).obj_id
    start = time.perf_counter()
    estimator, seconds = _train(row, config, root, obj_id, progress)
    rgb = evaluate_poses(estimator, root, obj_id, progress=progress)
    evaluations = {
        "rgb": rgb,
        "rgb_gt_mask": evaluate_poses(estimator, root, obj_id, gt_mask=True, progress=progress),
        "rgbd": evaluate_depth_correction(estimator, rgb, root, obj_id),
    }
    consistency = evaluation_consistency(evaluations["rgb"], root, obj_id)
    result = {
        "row": dataclasses.asdict(row),
        "label": row.label(),
        "seconds": {**seconds, "total": time.perf_counter() - start},
        "poses": {variant: e.summary for variant, e in evaluations.items()},
        "consistency": {
            name: float(np.mean([getattr(c, name) for c in consistency]))
            for name in ("identity", "any", "single")
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as handle:
        json.dump(result, handle, indent=1)
    return result


def _uses_pipeline_data(row: AblationRow) -> bool:
    return row.train_views is None and row.masks == "gt" and row.stages == 2


def _relative_cost(row: AblationRow) -> int:
    """Rough training cost: 3 for a one-stage row (quick profile: 113 s) or one with more
    stage-2 steps, 2 for a row that refits stage 1 (~95 s), 1 for one that reuses the cached
    stage 1 (~60 s)."""
    if row.stages == 1 or row.steps is not None:
        return 3
    return 1 if _uses_pipeline_data(row) else 2


def _cached_stage1(name: str, config: SeriesConfig, progress: bool) -> None:
    root = synthetic_dataset(config.data, progress=False)
    stage1_model(root, make_object(name).obj_id, config.stage1, config.seed, progress=progress)


def _one_thread() -> None:
    torch.set_num_threads(1)


def run_rows(
    rows: list[AblationRow], config: SeriesConfig, workers: int = 2, progress: bool = True
) -> list[dict]:
    """`run_row` for every row, cached rows read back, missing ones run ``workers`` at a time.

    Args:
        rows: the experiments.
        config: the series configuration.
        workers: worker processes (one torch thread each); 1 runs the rows here, one by one.
        progress: show a progress bar over the rows.

    Returns:
        One result per row, in order.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    results: dict[int, dict] = {}
    missing = []
    for k, row in enumerate(rows):
        path = _cache_path(row, config)
        if path.exists():
            results[k] = json.loads(path.read_text())
        else:
            missing.append(k)
    bar = tqdm(total=len(rows), initial=len(results), desc="ablation rows", disable=not progress)
    root = synthetic_dataset(config.data, progress=progress)  # generated once, before the workers
    # Rows on the pipeline's data share their object's cached stage 1: fit each missing one
    # first, here with all threads (stage 1 scales with threads, stage 2 much less), so that two
    # rows of one object do not both fit it at the same time.
    for name in sorted({rows[k].object for k in missing if _uses_pipeline_data(rows[k])}):
        _cached_stage1(name, config, progress)
    # Likewise the pipeline U-Nets that start other rows' (``cnn_from``), trained here if missing.
    for name in sorted({rows[k].cnn_from for k in missing if rows[k].cnn_from is not None}):
        obj_id = make_object(name).obj_id
        stage2_model(root, obj_id, config.stage1, config.stage2, config.seed, progress)
    if workers == 1 or len(missing) <= 1:
        for k in missing:
            results[k] = run_row(rows[k], config, progress=False)
            bar.update(1)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_one_thread) as pool:
            # Longest first, so that two workers finish close together.
            order = sorted(missing, key=lambda k: -_relative_cost(rows[k]))
            futures = {pool.submit(run_row, rows[k], config, False): k for k in order}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                bar.update(1)
    bar.close()
    return [results[k] for k in range(len(rows))]
