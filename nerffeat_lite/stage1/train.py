"""Stage 1: fit a density + colour field to posed, segmented crops (colour + silhouette losses).

Each step draws rays from all training views, half inside the masks and half outside (so the object
is never starved and the empty space is carved), renders them through the field in the normalised
frame, and minimises ``pseudo_huber(C - C') + w_s * pseudo_huber(S - S')`` (the paper's colour and
silhouette terms; the public code uses pseudo-Huber with scale 0.1). The learning rate decays
exponentially; the grid field trains coarse-to-fine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from tqdm.auto import tqdm

from nerffeat_lite.fields import GridField, NerfMLPField, OccupancyMaskedField
from nerffeat_lite.geometry.bounds import Bounds, estimate_bounds
from nerffeat_lite.geometry.cameras import camera_rays, pixel_grid
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import render_rays
from nerffeat_lite.views import PosedViews

__all__ = [
    "FIELD_CLASSES",
    "Stage1Config",
    "Stage1Model",
    "TrainingRays",
    "fit_stage1",
    "make_field",
    "make_optimizer",
    "pseudo_huber",
    "stage1_loss",
]

UNIT_BOX = (torch.full((3,), -1.0), torch.full((3,), 1.0))
FIELD_CLASSES = {"grid": GridField, "mlp": NerfMLPField}


@dataclass(frozen=True)
class Stage1Config:
    """Stage-1 settings (presets in `nerffeat_lite.config`).

    Attributes:
        field: ``"grid"`` (dense voxel grid + small colour head, the fast CPU default) or
            ``"mlp"`` (the paper's positional-encoding MLPs).
        crop_size: side of the square training crops, pixels.
        steps: optimisation steps; the learning-rate schedule and the upsampling follow them, so
            a run is reproducible. The default, 900, gains about 0.3 dB of held-out PSNR over 700
            for a quarter more time (see docs/decisions.md).
        max_seconds: safety cap on wall time: training stops early past it (the history shows
            how many steps ran). It is generous on purpose: a cap that bites makes results
            depend on machine speed.
        rays_per_step: rays per step.
        inside_fraction: fraction of each batch drawn inside the masks.
        n_samples: samples per ray.
        grid_resolution: final grid resolution (grid field).
        coarse_resolution: starting grid resolution (grid field); upsampled at ``upsample_at``.
        upsample_at: training progress in [0, 1] at which the grid is upsampled.
        lr_grid: learning rate of grid values (grid field).
        lr_head: learning rate of the colour head (grid field) or of the whole MLP field.
        lr_final_factor: the learning rate decays exponentially to this fraction.
        silhouette_weight: weight of the silhouette loss.
        tv_weight: total-variation weight on the grid (grid field).
        huber_scale: pseudo-Huber scale.
        mlp_harmonics: harmonics of the MLP's positional encoding (paper: 60).
        mlp_width: width of the MLP field (paper: 256).
    """

    field: str = "grid"
    crop_size: int = 64
    steps: int = 900
    max_seconds: float = 600.0
    rays_per_step: int = 2048
    inside_fraction: float = 0.5
    n_samples: int = 48
    grid_resolution: int = 64
    coarse_resolution: int = 32
    upsample_at: float = 0.3
    lr_grid: float = 0.1
    lr_head: float = 5e-3
    lr_final_factor: float = 0.1
    silhouette_weight: float = 1.0
    tv_weight: float = 0.0
    huber_scale: float = 0.1
    mlp_harmonics: int = 60
    mlp_width: int = 256

    def __post_init__(self) -> None:
        if self.field not in ("grid", "mlp"):
            raise ValueError(f"field must be 'grid' or 'mlp', got {self.field!r}")
        if self.steps < 1 or self.rays_per_step < 2 or self.n_samples < 1:
            raise ValueError("steps, rays_per_step and n_samples must be positive")
        if not 0.0 < self.inside_fraction < 1.0:
            raise ValueError(f"inside_fraction must be in (0, 1), got {self.inside_fraction}")
        if self.max_seconds <= 0:
            raise ValueError(f"max_seconds must be positive, got {self.max_seconds}")


@dataclass
class Stage1Model:
    """A fitted stage-1 field with what is needed to use it.

    Attributes:
        field: the trained field (normalised frame).
        bounds: the normalised frame, estimated from masks and poses.
        anchor: ``(4, 4)`` anchor pose (object to anchor camera, mm).
        config: the settings it was trained with.
        history: per-step records (``step``, ``seconds``, ``loss``, ``psnr``) and any evaluations.
    """

    field: torch.nn.Module
    bounds: Bounds
    anchor: torch.Tensor
    config: Stage1Config
    history: list[dict] = field(default_factory=list)

    @property
    def renderable(self) -> OccupancyMaskedField:
        """The field restricted to the visual hull: what is trained, rendered and evaluated."""
        return OccupancyMaskedField(self.field, self.bounds.hull_contains)


def make_field(config: Stage1Config) -> torch.nn.Module:
    """The field named by ``config.field`` at its starting resolution."""
    if config.field == "grid":
        return GridField(resolution=config.coarse_resolution)
    return NerfMLPField(
        n_harmonics=config.mlp_harmonics, width=config.mlp_width, initial_silhouette=0.1
    )


def pseudo_huber(residual: torch.Tensor, scale: float) -> torch.Tensor:
    """Mean pseudo-Huber loss ``scale^2 (sqrt(1 + (r / scale)^2) - 1)``: L2 near 0, L1 far."""
    return (scale**2 * (torch.sqrt(1.0 + (residual / scale) ** 2) - 1.0)).mean()


@dataclass
class TrainingRays:
    """Every pixel of every training view as a ray in the normalised frame, clipped to the box of
    the visual hull (rays missing it are dropped: they are empty by construction), split into
    pixels inside and outside the masks.

    Attributes:
        origins: ``(M, 3)``; directions: ``(M, 3)`` z-normalised; near, far: ``(M,)``;
        colours: ``(M, 3)`` target colours; inside: ``(M,)`` bool mask targets;
        inside_index, outside_index: indices of the rays of each kind.
    """

    origins: torch.Tensor
    directions: torch.Tensor
    near: torch.Tensor
    far: torch.Tensor
    colours: torch.Tensor
    inside: torch.Tensor
    inside_index: torch.Tensor
    outside_index: torch.Tensor

    @classmethod
    def from_views(cls, views: PosedViews, bounds: Bounds) -> TrainingRays:
        """Build the rays of all views (float32) in the frame of ``bounds``."""
        n, size = len(views), views.images.shape[1]
        poses = torch.as_tensor(bounds.normalise_pose(views.world_to_camera.numpy()))
        pixels = pixel_grid(size, size, dtype=torch.float64).expand(n, -1, -1)
        origins, directions = camera_rays(views.K, poses, pixels)
        origins, directions = origins.reshape(-1, 3).float(), directions.reshape(-1, 3).float()
        # Sample only where the object can be: the box of the visual hull, inside the cube.
        box_min, box_max = (torch.as_tensor(c, dtype=torch.float32) for c in bounds.normalised_box)
        near, far, hit = ray_box_intersection(origins, directions, box_min, box_max)
        inside = views.masks.reshape(-1)
        if not hit[inside].all():
            raise ValueError("some mask pixels' rays miss the bounding volume: bounds too tight")
        keep = torch.nonzero(hit).squeeze(-1)
        inside = inside[keep]
        return cls(
            origins=origins[keep],
            directions=directions[keep],
            near=near[keep],
            far=far[keep],
            colours=views.images.reshape(-1, 3)[keep].float(),
            inside=inside,
            inside_index=torch.nonzero(inside).squeeze(-1),
            outside_index=torch.nonzero(~inside).squeeze(-1),
        )

    def batch(self, count: int, inside_fraction: float, generator: torch.Generator) -> torch.Tensor:
        """Indices of ``count`` rays, ``inside_fraction`` of them inside the masks."""
        n_in = round(count * inside_fraction)
        pick_in = torch.randint(len(self.inside_index), (n_in,), generator=generator)
        pick_out = torch.randint(len(self.outside_index), (count - n_in,), generator=generator)
        return torch.cat([self.inside_index[pick_in], self.outside_index[pick_out]])


def make_optimizer(model: torch.nn.Module, config: Stage1Config) -> torch.optim.Optimizer:
    """Adam over the field's parameter groups (grid values and colour head have their own rates)."""
    if isinstance(model, GridField):
        groups = [
            {"params": list(model.grid_parameters()), "lr": config.lr_grid},
            {"params": list(model.head_parameters()), "lr": config.lr_head},
        ]
    else:
        groups = [{"params": list(model.parameters()), "lr": config.lr_head}]
    for group in groups:
        group["initial_lr"] = group["lr"]
    # The fused kernel updates the dense grid several times faster than the default on a CPU.
    return torch.optim.Adam(groups, betas=(0.9, 0.99), fused=True)


def stage1_loss(
    model: Stage1Model,
    rays: TrainingRays,
    generator: torch.Generator,
    renderable: OccupancyMaskedField | None = None,
) -> tuple[torch.Tensor, float]:
    """One batch's stage-1 loss: pseudo-Huber colour + silhouette (+ grid total variation).

    Args:
        model: the model being fitted.
        rays: the training rays.
        generator: draws the batch and the samples.
        renderable: ``model.renderable`` (pass it to avoid rebuilding it every step).

    Returns:
        ``(loss, colour MSE)``.
    """
    config = model.config
    renderable = renderable if renderable is not None else model.renderable
    index = rays.batch(config.rays_per_step, config.inside_fraction, generator)
    samples = stratified_samples(
        rays.near[index], rays.far[index], config.n_samples, generator=generator
    )
    out = render_rays(renderable, rays.origins[index], rays.directions[index], samples)
    colour_error = out.colour - rays.colours[index]
    silhouette_error = out.silhouette - rays.inside[index].float()
    loss = pseudo_huber(colour_error, config.huber_scale) + config.silhouette_weight * (
        pseudo_huber(silhouette_error, config.huber_scale)
    )
    if isinstance(model.field, GridField) and config.tv_weight > 0:
        loss = loss + config.tv_weight * model.field.total_variation()
    return loss, colour_error.detach().pow(2).mean().item()


def fit_stage1(
    views: PosedViews,
    config: Stage1Config,
    seed: int = 0,
    progress: bool = True,
    callback: Callable[[int, Stage1Model], None] | None = None,
    callback_every: int = 100,
) -> Stage1Model:
    """Fit density and colour to the training views (weak labels only).

    Args:
        views: training crops with poses relative to the anchor (`nerffeat_lite.views`).
        config: settings.
        seed: seed of the model initialisation and of the ray and sample draws.
        progress: show a progress bar.
        callback: called as ``callback(step, model)`` every ``callback_every`` steps and at the
            end (e.g. to refresh figures or evaluate held-out views); its time is not counted in
            the history's ``seconds`` nor against ``max_seconds``.
        callback_every: steps between callbacks.

    Returns:
        The fitted `Stage1Model`; ``history`` has one record per step.
    """
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    bounds = estimate_bounds(views.masks.numpy(), views.K.numpy(), views.world_to_camera.numpy())
    rays = TrainingRays.from_views(views, bounds)
    model = Stage1Model(make_field(config), bounds, views.anchor, config)
    renderable = model.renderable
    optimizer = make_optimizer(model.field, config)
    upsampled = config.field != "grid"
    start = time.perf_counter()
    bar = tqdm(total=config.steps, desc=f"stage 1 ({config.field})", disable=not progress)
    for step in range(1, config.steps + 1):
        if time.perf_counter() - start > config.max_seconds:
            break
        fraction = (step - 1) / config.steps
        if not upsampled and fraction >= config.upsample_at:
            model.field.upsample(config.grid_resolution)
            optimizer = make_optimizer(model.field, config)
            upsampled = True
        for group in optimizer.param_groups:
            group["lr"] = group["initial_lr"] * config.lr_final_factor**fraction
        loss, mse = stage1_loss(model, rays, generator, renderable)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        model.history.append(
            {
                "step": step,
                "seconds": time.perf_counter() - start,
                "loss": loss.item(),
                "psnr": -10.0 * math.log10(max(mse, 1e-10)),
            }
        )
        bar.update(1)
        bar.set_postfix(loss=f"{loss.item():.4f}", psnr=f"{model.history[-1]['psnr']:.1f}")
        if callback is not None and step % callback_every == 0:
            paused = time.perf_counter()
            callback(step, model)
            start += time.perf_counter() - paused  # the clock measures training only
    bar.close()
    if callback is not None:
        callback(model.history[-1]["step"], model)
    return model
