"""The paper's one-stage ablation: geometry, colour, features and CNN trained together from scratch.

NeRF-Feat trains in two stages: first the NeRF's density and colour, then, with the geometry
frozen, the feature field and the U-Net. The paper justifies this by training everything at once
(LineMOD ADD 99.1 two stages vs 82.1 one stage): "feature learning gets intertwined with geometry
learning". Here every step adds the stage-1 loss (colour + silhouette on a ray batch) to the
stage-2 loss (InfoNCE + the mask loss); the positives' surface points are the expected termination
points of the **current** density, so the contrastive loss also moves the geometry. The negatives'
surface points come from the current density too, without gradient (as the pool of all training
views in stage 2). The grid is upsampled at the same fraction of training as in stage 1.

The one-stage run gets ``stage2.steps`` joint steps: as many feature updates as the two-stage
pipeline, but no geometry steps before them (the two-stage pipeline runs ``stage1.steps`` more),
within the two stages' ``max_seconds`` together.
"""

from __future__ import annotations

import dataclasses

import torch

from nerffeat_lite.geometry.bounds import estimate_bounds
from nerffeat_lite.geometry.cameras import camera_rays
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import render_rays
from nerffeat_lite.stage1.train import (
    Stage1Config,
    Stage1Model,
    TrainingRays,
    make_field,
    make_optimizer,
    stage1_loss,
)
from nerffeat_lite.stage2.config import Stage2Config
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.mask_loss import mask_loss
from nerffeat_lite.stage2.prefetch import batch_stream
from nerffeat_lite.stage2.surface import SurfaceMaps
from nerffeat_lite.stage2.train import (
    Stage2Model,
    TrainingBatches,
    cnn_outputs_at,
    feature_optimizer,
    train_steps,
    untrained_stage2,
)
from nerffeat_lite.views import PosedViews

__all__ = ["fit_one_stage"]


def _expected_surface(
    stage1: Stage1Model,
    origins: torch.Tensor,
    directions: torch.Tensor,
    generator: torch.Generator,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(N, 3)`` expected termination points of rays of the current density, and ``(N,)`` bool
    whether the ray hit the object (inside the box and silhouette > 0.5)."""
    box_min, box_max = (
        torch.as_tensor(c, dtype=torch.float32) for c in stage1.bounds.normalised_box
    )
    near, far, hit = ray_box_intersection(origins, directions, box_min, box_max)
    far = torch.where(hit, far, near)
    samples = stratified_samples(near, far, stage1.config.n_samples, generator=generator)
    out = render_rays(stage1.renderable, origins, directions, samples)
    return origins + out.depth[:, None] * directions, hit & (out.silhouette.detach() > 0.5)


def fit_one_stage(
    stage1_views: PosedViews,
    stage2_views: PosedViews,
    stage1_config: Stage1Config,
    stage2_config: Stage2Config,
    seed: int = 0,
    progress: bool = True,
) -> Stage2Model:
    """Train density, colour, feature field and U-Net together (see the module docstring).

    Args:
        stage1_views: segmented training crops (as `nerffeat_lite.stage1.train.fit_stage1` takes).
        stage2_views: the same views unsegmented, at ``stage2_config.crop_size``.
        stage1_config: geometry settings (field, rays per step, samples, rates, upsampling).
        stage2_config: feature settings; ``steps`` is the number of joint steps.
        seed: seed of everything random.
        progress: show a progress bar.

    Returns:
        A `Stage2Model` whose ``stage1`` was trained jointly (its history is the joint one).
    """
    if stage1_views.im_ids != stage2_views.im_ids:
        raise ValueError("stage1_views and stage2_views must be the same views")
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    bounds = estimate_bounds(
        stage1_views.masks.numpy(), stage1_views.K.numpy(), stage1_views.world_to_camera.numpy()
    )
    rays = TrainingRays.from_views(stage1_views, bounds)
    stage1 = Stage1Model(make_field(stage1_config), bounds, stage1_views.anchor, stage1_config)
    model = untrained_stage2(stage1, stage2_config, seed)
    model.cnn.train()
    model.feature_field.train()
    optimizers = [feature_optimizer(model), make_optimizer(stage1.field, stage1_config)]
    # Pixels are drawn inside the masks; their surface points are rendered at every step.
    masks = stage2_views.masks
    placeholder = SurfaceMaps(points=torch.zeros(*masks.shape, 3), valid=masks)
    batches = TrainingBatches(stage2_views, placeholder, stage2_config, seed)
    stream = batch_stream(batches, stage2_config.steps)
    poses = torch.as_tensor(bounds.normalise_pose(stage2_views.world_to_camera.numpy())).float()
    K = stage2_views.K.float()
    upsampled = stage1_config.field != "grid"
    state = {"step": 0, "upsampled": upsampled}

    def step_losses() -> dict[str, torch.Tensor]:
        state["step"] += 1
        fraction = (state["step"] - 1) / stage2_config.steps
        if not state["upsampled"] and fraction >= stage1_config.upsample_at:
            stage1.field.upsample(stage1_config.grid_resolution)
            optimizers[1] = make_optimizer(stage1.field, stage1_config)
            state["upsampled"] = True
        for group in optimizers[1].param_groups:
            group["lr"] = group["initial_lr"] * stage1_config.lr_final_factor**fraction
        geometry, _ = stage1_loss(stage1, rays, generator)
        batch = next(stream)
        index = batch.index
        origins, directions = camera_rays(K[index], poses[index], batch.pixels)
        points, hit = _expected_surface(
            stage1, origins.reshape(-1, 3), directions.reshape(-1, 3), generator
        )
        shape = batch.pixels.shape[:2]
        keys = model.feature_field(points.reshape(*shape, 3))
        keys = keys + stage2_config.key_noise * torch.randn_like(keys)
        with torch.no_grad():
            draw = rays.inside_index[
                torch.randint(
                    len(rays.inside_index), (stage2_config.negatives,), generator=generator
                )
            ]
            negative_points, _ = _expected_surface(
                stage1, rays.origins[draw], rays.directions[draw], generator
            )
        negatives = model.feature_field(negative_points)
        queries, mask_logits = cnn_outputs_at(
            model.cnn, batch.augmented.images, batch.augmented.pixels
        )
        weights = batch.augmented.visible.float() * hit.reshape(shape).float()
        contrastive = info_nce(queries, keys, negatives, weights=weights)
        mask = mask_loss(mask_logits, batch.augmented.masks, stage2_config.mask_dice)
        loss = geometry + contrastive + stage2_config.mask_weight * mask
        return {"loss": loss, "geometry": geometry, "contrastive": contrastive, "mask": mask}

    # A joint step costs a geometry and a feature step (and renders the positives' surface): the
    # run's safety cap is the two stages' caps together, so that it is not what ends the run.
    joint = dataclasses.replace(
        stage2_config, max_seconds=stage1_config.max_seconds + stage2_config.max_seconds
    )
    train_steps(joint, optimizers, step_losses, model.history, "one stage", progress)
    stage1.history = model.history
    model.cnn.eval()
    model.feature_field.eval()
    return model
