"""Stage 2: learn a feature field (SIREN) and a U-Net together with InfoNCE, geometry frozen.

Each step takes a batch of training views of the object, samples pixels inside their masks and
looks up the surface point behind each (cached from the frozen stage-1 density, see
`nerffeat_lite.stage2.surface`). The images, masks and pixel coordinates are augmented together
(`nerffeat_lite.stage2.augment`), so a pixel's CNN feature is read where its content went. The loss
pulls each CNN feature ``F_i`` towards the SIREN feature ``G_i`` of its surface point and away
from the features ``Z_j`` of surface points drawn from all training views (`info_nce`), plus a
BCE and soft Dice term that trains the U-Net's mask head on the augmented visible mask
(`nerffeat_lite.stage2.mask_loss`).

Learning rates warm up linearly and then decay exponentially; the CNN and the feature field have
separate rates (the paper: 3e-4 and 3e-5 over 60k steps; a short CPU run needs larger ones).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from nerffeat_lite.fields.siren import SirenField
from nerffeat_lite.stage1.train import Stage1Model
from nerffeat_lite.stage2.augment import AugmentedBatch, Augmenter, background_bank
from nerffeat_lite.stage2.config import Stage2Config
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.mask_loss import mask_loss
from nerffeat_lite.stage2.prefetch import batch_stream
from nerffeat_lite.stage2.surface import SurfaceMaps, surface_maps
from nerffeat_lite.stage2.unet import UNet
from nerffeat_lite.views import PosedViews

__all__ = [
    "Stage2Model",
    "TrainingBatch",
    "TrainingBatches",
    "chance_loss",
    "cnn_outputs_at",
    "feature_optimizer",
    "fit_stage2",
    "make_unet",
    "sample_features",
    "train_steps",
    "untrained_stage2",
]


@dataclass
class Stage2Model:
    """The trained feature field and CNN, with the frozen stage-1 model they belong to.

    Attributes:
        stage1: the stage-1 model (geometry, normalised frame, anchor).
        feature_field: SIREN over the normalised frame.
        cnn: U-Net, images -> features and mask logits.
        config: settings.
        history: per-step records (``step``, ``seconds``, ``loss``, ``contrastive``, ``mask``).
    """

    stage1: Stage1Model
    feature_field: SirenField
    cnn: UNet
    config: Stage2Config
    history: list[dict] = field(default_factory=list)


def sample_features(
    feature_images: torch.Tensor, pixels: torch.Tensor, stride: int = 1
) -> torch.Tensor:
    """Bilinearly sample feature images at sub-pixel coordinates.

    Args:
        feature_images: ``(B, F, h, w)`` at ``1 / stride`` of the pixels' image resolution.
        pixels: ``(B, P, 2)`` as ``(u, v)`` in the full-resolution image, pixel centres at
            integers.
        stride: resolution factor. Pixel ``u`` reads ``(u + 0.5) / stride - 0.5`` of the feature
            image, the point that bilinear upsampling by ``stride`` (``align_corners=False``)
            places at pixel ``u``: at integer pixels the result equals sampling the upsampled
            image, without computing it.

    Returns:
        ``(B, P, F)``; outside the image the border value (as the upsampling clamps).
    """
    height, width = feature_images.shape[-2:]
    source = (pixels + 0.5) / stride - 0.5
    scale = pixels.new_tensor([2.0 / max(width - 1, 1), 2.0 / max(height - 1, 1)])
    grid = (source * scale - 1.0)[:, :, None]  # (B, P, 1, 2), align_corners=True convention
    sampled = F.grid_sample(
        feature_images, grid, mode="bilinear", padding_mode="border", align_corners=True
    )
    return sampled[..., 0].transpose(1, 2)


def cnn_outputs_at(
    cnn: UNet, images: torch.Tensor, pixels: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The U-Net's features at sub-pixel ``pixels`` and its full-resolution mask logits.

    The feature channels are sampled from the U-Net's output before its final upsampling
    (`sample_features` with the stem's stride), which at integer pixels gives `UNet.forward`'s
    values; only the mask channel is upsampled. With the default stride 2 this saves about 10 % of
    a training step (`benchmarks/stage2_step.py`: 63.8 vs 72.0 ms), mostly the upsampling's
    backward pass over 12 channels.

    Args:
        cnn: the U-Net.
        images: ``(B, 3, H, W)``.
        pixels: ``(B, P, 2)`` as ``(u, v)``.

    Returns:
        ``(B, P, F)`` features and ``(B, H, W)`` mask logits.
    """
    outputs = cnn.strided_outputs(images)
    features = sample_features(outputs[:, :-1], pixels, cnn.stem_stride)
    mask_logits = cnn.upsampled(outputs[:, -1:], *images.shape[-2:])[:, 0]
    return features, mask_logits


def feature_optimizer(model: Stage2Model) -> torch.optim.Optimizer:
    """Adam with the U-Net and the feature field as groups, each with its peak rate (``"peak"``)."""
    config = model.config
    groups = [
        {"params": list(model.cnn.parameters()), "lr": config.lr_cnn, "peak": config.lr_cnn},
        {
            "params": list(model.feature_field.parameters()),
            "lr": config.lr_field,
            "peak": config.lr_field,
        },
    ]
    return torch.optim.Adam(groups)


def _sample_pixels(
    valid: torch.Tensor, count: int, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """``count`` random valid pixels (with replacement) of each view: rows and columns."""
    rows, cols = [], []
    for view_valid in valid:
        flat = torch.nonzero(view_valid.reshape(-1)).squeeze(-1)
        pick = flat[torch.randint(flat.numel(), (count,), generator=generator)]
        rows.append(pick // valid.shape[-1])
        cols.append(pick % valid.shape[-1])
    return torch.stack(rows), torch.stack(cols)


def make_unet(config: Stage2Config, output_features: int) -> UNet:
    """A freshly initialised U-Net with the configuration's ``unet`` settings and
    ``output_features`` output channels besides the mask logit (stage 2: ``feature_dim``; the
    regression baseline, `nerffeat_lite.baselines.regression`: 3 coordinates)."""
    return UNet(
        output_features,
        config.unet.widths,
        config.unet.stem_stride,
        config.unet.dtype,
        config.unet.norm,
        config.unet.upsample,
        config.unet.bottleneck_dilation,
    )


def _initial_model(stage1: Stage1Model, config: Stage2Config) -> Stage2Model:
    return Stage2Model(
        stage1=stage1,
        feature_field=SirenField(
            config.feature_dim,
            config.feature_field.width,
            config.feature_field.layers,
            config.feature_field.omega0,
        ),
        cnn=make_unet(config, config.feature_dim),
        config=config,
    )


def _start_from(cnn: UNet, initial: UNet) -> None:
    """Copy ``initial``'s weights into ``cnn``; a clear error when the architectures differ."""
    if not isinstance(initial, UNet) or initial.config() != cnn.config():
        found = initial.config() if isinstance(initial, UNet) else type(initial).__name__
        raise ValueError(
            f"initial_cnn must be a UNet with this configuration's architecture {cnn.config()}, "
            f"got {found}"
        )
    cnn.load_state_dict(initial.state_dict())


def untrained_stage2(stage1: Stage1Model, config: Stage2Config, seed: int = 0) -> Stage2Model:
    """The feature field and U-Net exactly as `fit_stage2` initialises them for this seed, before
    any step: the chance level that a trained model is compared with."""
    torch.manual_seed(seed)
    model = _initial_model(stage1, config)
    model.cnn.eval()
    model.feature_field.eval()
    return model


@dataclass
class TrainingBatch:
    """One step's views.

    Attributes:
        augmented: the augmented images, masks and pixels (`nerffeat_lite.stage2.augment`).
        points: ``(B, P, 3)`` surface points (normalised frame) behind the sampled pixels.
        index: ``(B,)`` the views' positions in the training set.
        pixels: ``(B, P, 2)`` the sampled pixels ``(u, v)`` before augmentation.
    """

    augmented: AugmentedBatch
    points: torch.Tensor
    index: torch.Tensor
    pixels: torch.Tensor


class TrainingBatches:
    """Augmented batches of training views, with the surface point behind each sampled pixel.

    Shared by `fit_stage2` and the regression baseline (`nerffeat_lite.baselines.regression`), so
    both see
    the same views, pixel draws and augmentations for a seed.

    Args:
        views: training views (crops at ``config.crop_size``).
        surfaces: their `surface_maps`.
        config: batch size, positives per image, augmentation, backgrounds.
        seed: seed of the batches, pixel draws and augmentations.
    """

    def __init__(
        self, views: PosedViews, surfaces: SurfaceMaps, config: Stage2Config, seed: int
    ) -> None:
        if views.images.shape[1] != config.crop_size:
            raise ValueError(
                f"views are {views.images.shape[1]} px crops but config.crop_size is "
                f"{config.crop_size}"
            )
        if not surfaces.valid.flatten(1).any(1).all():
            raise ValueError(
                "a training view has no surface pixel: is stage 1 fitted to these views?"
            )
        self.surfaces, self.config = surfaces, config
        self.pool = surfaces.pool()
        self.generator = torch.Generator().manual_seed(seed)
        # kornia draws from torch's global generator: `next` swaps in this state of its own, so
        # the stream does not depend on what else draws (and a prefetching worker's copy,
        # `nerffeat_lite.stage2.prefetch`, makes the same batches).
        self._global_state = torch.Generator().manual_seed(seed + 1).get_state()
        self._negatives = torch.Generator().manual_seed(seed + 2)
        self.augment = Augmenter(
            config.augment,
            background_bank(config.backgrounds, config.crop_size, seed, config.background_context),
        )
        self.images = views.images.permute(0, 3, 1, 2).contiguous()
        self.masks = views.masks
        self.batch = min(config.batch_images, len(views))

    def next(self) -> TrainingBatch:
        """One batch of views, pixels drawn among their valid surface pixels; draws only from
        this object's random state (torch's global state is left as it was)."""
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._global_state)
            index = torch.randperm(len(self.images), generator=self.generator)[: self.batch]
            rows, cols = _sample_pixels(
                self.surfaces.valid[index], self.config.positives_per_image, self.generator
            )
            points = self.surfaces.points[index[:, None], rows, cols]
            pixels = torch.stack([cols, rows], dim=-1).float()
            augmented = self.augment(self.images[index], self.masks[index], pixels)
            self._global_state = torch.get_rng_state()
        return TrainingBatch(augmented, points, index, pixels)

    def negative_points(self, count: int) -> torch.Tensor:
        """``(count, 3)`` surface points drawn from all training views (a random state apart
        from `next`'s, so a prefetched stream leaves these draws unchanged)."""
        return self.pool[torch.randint(self.pool.shape[0], (count,), generator=self._negatives)]


def train_steps(
    config: Stage2Config,
    optimizers: list[torch.optim.Optimizer],
    step_losses: Callable[[], dict[str, torch.Tensor]],
    history: list[dict],
    description: str,
    progress: bool = True,
    callback: Callable[[int], None] | None = None,
    callback_every: int = 100,
) -> None:
    """The optimisation loop: learning-rate schedule, ``config.steps`` steps (or until
    ``config.max_seconds``), history, progress bar and callbacks.

    Args:
        config: steps, schedule and time cap.
        optimizers: stepped together after one backward pass; groups with a ``"peak"`` rate
            follow ``config.learning_rate_factor`` (others are left to ``step_losses``). The
            list is read every step, so ``step_losses`` may replace an optimizer in it.
        step_losses: computes one step's losses; ``"loss"`` is minimised, every entry is
            recorded in the history.
        history: the per-step records are appended here (``step``, ``seconds`` and the losses).
        description: progress-bar label.
        progress: show the progress bar.
        callback: called as ``callback(step)`` every ``callback_every`` steps and at the end; its
            time is excluded from the clock.
        callback_every: steps between callbacks.

    The steps run in the process's torch threads: on a 2-core AMD EPYC (AVX2, float32 U-Net) a
    default stage-2 step took 144.8 ms in one thread with a worker making the batches and
    107.5 ms in two threads with the batches made in the loop (`benchmarks.speed.prefetch
    --rounds 3`, side by side).
    `nerffeat_lite.experiments.ablation`'s workers run two one-thread trainings side by side
    instead. A
    model is reproducible for a thread count; another count changes float summation order and
    so the model slightly.
    """
    start = time.perf_counter()
    bar = tqdm(total=config.steps, desc=description, disable=not progress)
    for step in range(1, config.steps + 1):
        if time.perf_counter() - start > config.max_seconds:
            break
        for optimizer in optimizers:
            for group in optimizer.param_groups:
                if "peak" in group:
                    group["lr"] = group["peak"] * config.learning_rate_factor(step)
        losses = step_losses()
        for optimizer in optimizers:
            optimizer.zero_grad(set_to_none=True)
        losses["loss"].backward()
        for optimizer in optimizers:
            optimizer.step()
        record = {name: value.item() for name, value in losses.items()}
        history.append({"step": step, "seconds": time.perf_counter() - start, **record})
        bar.update(1)
        bar.set_postfix({name: f"{value:.3f}" for name, value in record.items() if name != "loss"})
        if callback is not None and step % callback_every == 0:
            paused = time.perf_counter()
            callback(step)
            start += time.perf_counter() - paused
    bar.close()
    if callback is not None and history:
        callback(history[-1]["step"])


def fit_stage2(
    stage1: Stage1Model,
    views: PosedViews,
    config: Stage2Config,
    seed: int = 0,
    progress: bool = True,
    surfaces: SurfaceMaps | None = None,
    callback: Callable[[int, Stage2Model], None] | None = None,
    callback_every: int = 100,
    batch_workers: int | None = None,
    initial_cnn: UNet | None = None,
) -> Stage2Model:
    """Train the feature field and the U-Net on the training views; stage 1 stays frozen.

    Args:
        stage1: fitted stage-1 model; its parameters are not modified.
        views: the training views (crops at ``config.crop_size``, relative to
            ``stage1.anchor``), best unsegmented (``load_views(..., segment=False)``): the
            augmentation pastes backgrounds through the masks, and a segmented crop's edge
            pixels, blended towards black, would teach the CNN a dark outline that test images
            do not have.
        config: settings.
        seed: seed of initialisation, batches, pixel draws and augmentations.
        progress: show a progress bar.
        surfaces: precomputed `surface_maps` of ``views`` (computed if None).
        callback: called as ``callback(step, model)`` every ``callback_every`` steps and at the
            end; its time is excluded from the history's clock.
        callback_every: steps between callbacks.
        batch_workers: `nerffeat_lite.stage2.prefetch.batch_stream`'s ``workers`` (None: its
        default);
            the model is the same either way.
        initial_cnn: a trained U-Net (another object's) whose weights, BatchNorm statistics
            included, start this U-Net instead of the random initialisation (None); it must have
            this configuration's architecture and is not modified. The paper's U-Net starts
            from ImageNet weights, which are not available offline; another object's stage 2
            is the pretraining this series can give (notebook 05). The feature field starts
            from its random initialisation either way.

    Returns:
        The trained `Stage2Model`.
    """
    torch.manual_seed(seed)
    stage1.field.requires_grad_(False)
    surfaces = (
        surfaces if surfaces is not None else surface_maps(stage1, views, config.surface_samples)
    )
    model = _initial_model(stage1, config)
    if initial_cnn is not None:
        _start_from(model.cnn, initial_cnn)
    optimizer = feature_optimizer(model)
    batches = TrainingBatches(views, surfaces, config, seed)
    stream = batch_stream(batches, config.steps, batch_workers)

    def step_losses() -> dict[str, torch.Tensor]:
        batch = next(stream)
        augmented, points = batch.augmented, batch.points
        queries, mask_logits = cnn_outputs_at(model.cnn, augmented.images, augmented.pixels)
        keys = model.feature_field(points)
        keys = keys + config.key_noise * torch.randn_like(keys)
        negatives = model.feature_field(batches.negative_points(config.negatives))
        contrastive = info_nce(queries, keys, negatives, weights=augmented.visible.float())
        mask = mask_loss(mask_logits, augmented.masks, config.mask_dice)
        loss = contrastive + config.mask_weight * mask
        return {"loss": loss, "contrastive": contrastive, "mask": mask}

    def on_step(step: int) -> None:
        callback(step, model)
        model.cnn.train()  # an evaluating callback leaves it in eval mode (BatchNorm's matters)

    model.cnn.train()
    train_steps(
        config,
        [optimizer],
        step_losses,
        model.history,
        "stage 2",
        progress,
        on_step if callback is not None else None,
        callback_every,
    )
    model.cnn.eval()
    model.feature_field.eval()
    return model


def chance_loss(negatives: int) -> float:
    """InfoNCE of an untrained model whose logits are all equal: ``ln(J + 1)``."""
    return math.log(negatives + 1)
