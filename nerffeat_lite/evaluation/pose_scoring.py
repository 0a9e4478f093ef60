"""Score a pose estimator on a dataset's test images: one call per variant (mask source, depth).

This is evaluation: it reads the ground-truth poses and the CAD model's points (the only place,
with `nerffeat_lite.evaluation.metrics` and the ``evaluate`` command, that does). The estimator
itself sees
only what ``predict`` sees: the RGB image, its intrinsics, and on request the dataset's visible
mask and the sensor depth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from tqdm.auto import tqdm

from nerffeat_lite.bop import (
    BopDataset,
    BopFrame,
    load_depth,
    load_mask,
    load_model_points,
    load_models_info,
    load_rgb,
)
from nerffeat_lite.evaluation.metrics import PoseErrors, pose_errors, symmetry_transforms
from nerffeat_lite.evaluation.recall import summarise
from nerffeat_lite.inference.prediction import PosePrediction

__all__ = ["CLEAN_VISIBILITY", "PoseEvaluation", "evaluate_depth_correction", "evaluate_poses"]

CLEAN_VISIBILITY = 0.95
"""Test views whose object is at least this visible are "clean", the others "occluded"."""


class Estimator(Protocol):
    def predict(
        self,
        rgb: np.ndarray,
        K: np.ndarray,
        mask: np.ndarray | None = None,
        depth_mm: np.ndarray | None = None,
    ) -> PosePrediction: ...


class DepthCorrecting(Protocol):
    def depth_corrected(
        self, prediction: PosePrediction, K: np.ndarray, depth_mm: np.ndarray
    ) -> PosePrediction: ...


@dataclass
class PoseEvaluation:
    """Per-image results of one variant and their summaries.

    Attributes:
        frames: the test frames, in order.
        predictions: one `PosePrediction` per frame.
        errors: one `PoseErrors` per frame (`PoseErrors.missing` where no pose was found).
        summary: ``{"clean": ..., "occluded": ..., "all": ...}``, each `recall.summarise`'s dict
            (``add_recall``, ``adds_recall``, ``ar_mssd``, ``ar_mspd``, ``ar``, ``count``); a
            part without images is left out.
    """

    frames: list[BopFrame]
    predictions: list[PosePrediction]
    errors: list[PoseErrors]
    summary: dict[str, dict[str, float]]

    def part(self, name: str) -> list[int]:
        """Indices of the ``"clean"``, ``"occluded"`` or ``"all"`` frames."""
        return [k for k, f in enumerate(self.frames) if name == "all" or _part(f) == name]


def _part(frame: BopFrame) -> str:
    visible = 1.0 if frame.visib_fract is None else frame.visib_fract
    return "clean" if visible >= CLEAN_VISIBILITY else "occluded"


def evaluate_poses(
    estimator: Estimator,
    root: str | Path,
    obj_id: int,
    *,
    split: str = "test",
    gt_mask: bool = False,
    depth: bool = False,
    progress: bool = True,
) -> PoseEvaluation:
    """Estimate the pose of the object in every image of a split and score each estimate.

    Args:
        estimator: anything with `PoseEstimator.predict`'s signature.
        root: BOP dataset folder.
        obj_id: object id.
        split: split folder.
        gt_mask: give the estimator the dataset's visible mask (else it predicts its own).
        depth: give the estimator the sensor depth (the RGB-D variant).
        progress: show a progress bar.

    Returns:
        `PoseEvaluation`.
    """
    require = ("rgb", "mask_visib") + (("depth",) if depth else ())
    frames = BopDataset(root, split).frames(obj_id=obj_id, require=require)
    if not frames:
        raise ValueError(f"no images of obj_id {obj_id} in {root}/{split}")
    predictions = [
        estimator.predict(
            load_rgb(frame.rgb_path),
            frame.K,
            mask=load_mask(frame.mask_visib_path) if gt_mask else None,
            depth_mm=load_depth(frame.depth_path, frame.depth_scale) if depth else None,
        )
        for frame in tqdm(frames, desc=f"poses obj {obj_id}", disable=not progress, leave=False)
    ]
    return _scored(frames, predictions, root, obj_id)


def evaluate_depth_correction(
    estimator: DepthCorrecting, rgb: PoseEvaluation, root: str | Path, obj_id: int
) -> PoseEvaluation:
    """The RGB-D variant of an RGB evaluation, without running the CNN and PnP again.

    Each found pose is corrected with its frame's sensor depth (`PoseEstimator.depth_corrected`):
    the same poses as `evaluate_poses` with ``depth=True`` and the same mask source.

    Args:
        estimator: the estimator that made ``rgb``'s predictions.
        rgb: `evaluate_poses`'s result without depth.
        root: BOP dataset folder.
        obj_id: object id.

    Returns:
        `PoseEvaluation` of the corrected poses.
    """
    missing = [f.im_id for f in rgb.frames if f.depth_path is None]
    if missing:
        raise ValueError(f"no depth image for im_id {missing[:5]} of obj_id {obj_id} in {root}")
    predictions = [
        estimator.depth_corrected(p, f.K, load_depth(f.depth_path, f.depth_scale))
        for f, p in zip(rgb.frames, rgb.predictions, strict=True)
    ]
    return _scored(rgb.frames, predictions, root, obj_id)


def _scored(
    frames: list[BopFrame], predictions: list[PosePrediction], root: str | Path, obj_id: int
) -> PoseEvaluation:
    """Score one prediction per frame against the ground truth."""
    info = load_models_info(root)[obj_id]
    points = load_model_points(root, obj_id)
    symmetries = symmetry_transforms(info)
    errors = []
    for frame, prediction in zip(frames, predictions, strict=True):
        pose, truth = prediction.pose, frame.T_m2c
        errors.append(
            pose_errors(
                pose[:3, :3],
                pose[:3, 3],
                truth[:3, :3],
                truth[:3, 3],
                points,
                frame.K,
                info,
                symmetries=symmetries,
            )
            if prediction.success
            else PoseErrors.missing()
        )
    width = load_rgb(frames[0].rgb_path).shape[1]
    evaluation = PoseEvaluation(frames, predictions, errors, {})
    for name in ("clean", "occluded", "all"):
        index = evaluation.part(name)
        if index:
            evaluation.summary[name] = summarise([errors[k] for k in index], info.diameter, width)
    return evaluation
