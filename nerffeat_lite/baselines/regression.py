"""The regression baseline (NeRF-Pose style): the CNN regresses each pixel's NeRF surface point.

NeRF-Pose trains a CNN to predict, per pixel, the 3D coordinate of the surface point behind it
(supervised by the NeRF) and solves PnP on the predicted coordinates. Learning runs one way, from
the NeRF to the CNN: for a symmetric object two views that look identical have different
coordinates, so the regression is pulled towards their average, a point inside the object. NeRF-
Feat's contrastive features let the CNN give identical pixels identical features instead.

Here the baseline shares everything else with stage 2: the frozen stage-1 geometry and its surface
points (`nerffeat_lite.stage2.surface`), the U-Net (3 output channels + the mask logit), the batches
and
augmentations (`nerffeat_lite.stage2.train.TrainingBatches`), the schedule, and the inference
pipeline
(mask, crop, PnP-RANSAC; `nerffeat_lite.inference.estimator`). Loss: smooth L1 between the predicted
and
the NeRF surface coordinates (normalised frame) at the visible sampled pixels, plus the mask loss
(BCE and Dice, `nerffeat_lite.stage2.mask_loss`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from nerffeat_lite.inference.cloud_frame import object_points
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.inference.estimator import PoseEstimator
from nerffeat_lite.stage1.train import Stage1Model
from nerffeat_lite.stage2.config import Stage2Config
from nerffeat_lite.stage2.mask_loss import mask_loss
from nerffeat_lite.stage2.prefetch import batch_stream
from nerffeat_lite.stage2.surface import SurfaceMaps, surface_maps
from nerffeat_lite.stage2.train import (
    TrainingBatches,
    cnn_outputs_at,
    make_unet,
    train_steps,
)
from nerffeat_lite.stage2.unet import UNet
from nerffeat_lite.views import PosedViews

__all__ = ["RegressionEstimator", "RegressionModel", "fit_regression"]

SMOOTH_L1_BETA = 0.05
"""Smooth-L1 transition (normalised units, the object spans about 2): L1 beyond 2.5 % of it."""


@dataclass
class RegressionModel:
    """A trained coordinate-regression U-Net with the frozen stage-1 model it belongs to.

    Attributes:
        stage1: the stage-1 model (geometry, normalised frame, anchor).
        cnn: U-Net, images -> 3 normalised coordinates and a mask logit per pixel.
        config: stage-2 settings the baseline was trained with (crop, steps, batches, rates).
        history: per-step records (``step``, ``seconds``, ``loss``, ``coordinates``, ``mask``).
    """

    stage1: Stage1Model
    cnn: UNet
    config: Stage2Config
    history: list[dict] = field(default_factory=list)


def fit_regression(
    stage1: Stage1Model,
    views: PosedViews,
    config: Stage2Config,
    seed: int = 0,
    progress: bool = True,
    surfaces: SurfaceMaps | None = None,
    callback: Callable[[int, RegressionModel], None] | None = None,
    callback_every: int = 100,
) -> RegressionModel:
    """Train the coordinate-regression U-Net on the training views; stage 1 stays frozen.

    Args:
        stage1: fitted stage-1 model; its parameters are not modified.
        views: training views, unsegmented (as for `nerffeat_lite.stage2.train.fit_stage2`).
        config: stage-2 settings (the CNN's learning rate is ``config.lr_cnn``; the feature-field
            settings are unused).
        seed: seed of initialisation, batches, pixel draws and augmentations.
        progress: show a progress bar.
        surfaces: precomputed `surface_maps` of ``views`` (computed if None).
        callback: called as ``callback(step, model)`` every ``callback_every`` steps and at the
            end; its time is excluded from the clock.
        callback_every: steps between callbacks.

    Returns:
        The trained `RegressionModel`.
    """
    torch.manual_seed(seed)
    stage1.field.requires_grad_(False)
    surfaces = (
        surfaces if surfaces is not None else surface_maps(stage1, views, config.surface_samples)
    )
    cnn = make_unet(config, 3)
    model = RegressionModel(stage1, cnn, config)
    optimizer = torch.optim.Adam(
        [{"params": list(model.cnn.parameters()), "lr": config.lr_cnn, "peak": config.lr_cnn}]
    )
    batches = TrainingBatches(views, surfaces, config, seed)
    stream = batch_stream(batches, config.steps)

    def step_losses() -> dict[str, torch.Tensor]:
        batch = next(stream)
        augmented, points = batch.augmented, batch.points
        predicted, mask_logits = cnn_outputs_at(model.cnn, augmented.images, augmented.pixels)
        per_pixel = F.smooth_l1_loss(predicted, points, beta=SMOOTH_L1_BETA, reduction="none")
        weights = augmented.visible.float()
        regression = (per_pixel.sum(-1) * weights).sum() / weights.sum().clamp_min(1.0)
        mask = mask_loss(mask_logits, augmented.masks, config.mask_dice)
        loss = regression + config.mask_weight * mask
        return {"loss": loss, "coordinates": regression, "mask": mask}

    def on_step(step: int) -> None:
        callback(step, model)
        model.cnn.train()  # an evaluating callback leaves it in eval mode (BatchNorm's matters)

    model.cnn.train()
    train_steps(
        config,
        [optimizer],
        step_losses,
        model.history,
        "regression baseline",
        progress,
        on_step if callback is not None else None,
        callback_every,
    )
    model.cnn.eval()
    return model


class RegressionEstimator(PoseEstimator):
    """`PoseEstimator` whose 3D points are the CNN's regressed coordinates (no feature cloud).

    Mask, crop, PnP-RANSAC and the RGB-D shift are `PoseEstimator`'s; matches are ranked by the
    mask logit (the network's confidence that the pixel shows the object).

    Args:
        model: trained `RegressionModel`.
        config: inference settings (``cloud_spacing`` is unused).
    """

    def __init__(self, model: RegressionModel, config: InferenceConfig | None = None):
        self.model = model
        self.config = config or InferenceConfig()
        self.crop_size = model.config.crop_size
        model.cnn.eval()

    def correspondences(
        self, features: torch.Tensor, mask_logits: torch.Tensor
    ) -> tuple[torch.Tensor, np.ndarray]:
        """``(M, 3)`` regressed normalised coordinates -> scores (mask logits) and object-frame
        points (mm)."""
        return mask_logits, object_points(self.model.stage1, features)

    def match_pool(self, features: torch.Tensor, k: int) -> np.ndarray:
        """``(M, 1, 3)``: each pixel's regressed coordinate is its only candidate, so re-matching
        after PnP reduces to re-selecting the inliers and refining the pose on them."""
        return object_points(self.model.stage1, features)[:, None]

    def candidate_points(self, features: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """One candidate per pixel, its regressed coordinate (a regression has no others)."""
        return np.arange(len(features)), object_points(self.model.stage1, features)
