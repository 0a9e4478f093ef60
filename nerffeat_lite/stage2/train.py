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
from nerffeat_lite.stage2.augment import AugmentConfig, AugmentedBatch, Augmenter, background_bank
from nerffeat_lite.stage2.infonce import info_nce
from nerffeat_lite.stage2.mask_loss import mask_loss
from nerffeat_lite.stage2.prefetch import batch_stream
from nerffeat_lite.stage2.surface import SurfaceMaps, surface_maps
from nerffeat_lite.stage2.unet import COMPUTE_DTYPES, NORMS, UPSAMPLINGS, UNet, native_bfloat16
from nerffeat_lite.views import PosedViews

__all__ = [
    "Stage2Config",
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


@dataclass(frozen=True)
class Stage2Config:
    """Stage-2 settings (presets in `nerffeat_lite.config`).

    Attributes:
        crop_size: side of the square crops the CNN sees, pixels.
        steps: optimisation steps (the schedules follow them, so runs are reproducible). With
            BatchNorm (``unet_norm``), `benchmarks/stage2.py --steps N` on the gadget: 1700
            steps reached accuracy / IoU 0.844 / 0.857 in 178.1 s of training, 2000 steps
            0.871 / 0.861 (in 229.6 s on a busier machine). 1600 steps meet the accuracy
            target and took 123-191 s of training on 2 shared AMD EPYC cores (within the
            3-minute target except in the machine's slow phases).
        max_seconds: generous safety cap on wall time (training stops early past it).
        batch_images: training views per step (the paper: 16 images of the same object; 8 here
            buys twice the steps in the same CPU time).
        positives_per_image: masked pixels per image (the paper: 1024).
        negatives: surface points per step, drawn from all training views and shared by the
            batch's images (the paper draws 1024 per image; sharing costs ``batch_images`` times
            fewer feature-field evaluations for the same number of negatives per pixel).
        feature_dim: feature size (the paper: 12).
        unet_widths: U-Net channels per level, finest first. The finest level feeds the head
            its 12 features and mask logit, so its width is the bottleneck: after 1000 steps
            (`benchmarks/stage2.py --steps 1000 --set unet_widths=...`, one run each) held-out
            accuracy / IoU were 0.36 / 0.65 with (16, 32, 64), 0.54 / 0.72 with (32, 32, 64),
            0.54 / 0.75 with (48, 32, 64) and 0.49 / 0.71 with (32, 64, 128). Run in pairs,
            (48, 32, 64) took 1.35 times as long as (32, 32, 64) beside it, and (32, 64, 128)
            1.6 times (16, 32, 64); notebook 03's 2000 steps took 259 s with (32, 32, 64) against
            207 s with (16, 32, 64) the session before. At 1600 steps with 2.5-crop-wide
            backgrounds (`benchmarks/stage2.py [--seed S] [--object O] --set ...`, one run
            each), (32, 32, 64) with a 256-wide feature field reached 0.873 / 0.892 on the
            gadget (seed 0; 106 s), 0.863 / 0.896 (seed 1) and, on the brick, accuracy up to
            symmetry 0.361 with IoU 0.954 (119 s); (40, 40, 64) with a 128-wide field 0.908 /
            0.911 (124 s), 0.890 / 0.893 (146 s) and 0.438 / 0.961 (145 s); (48, 48, 64) 0.902 /
            0.914 (158 s; 0.919 / 0.903 with the 128-wide field), (32, 48, 96) 0.892 / 0.910
            (121 s) and a fourth level, (40, 40, 64, 128), 0.868 / 0.906 and 0.385 / 0.950. A
            U-Net forward + backward pass (batch 8, 64 px, one thread) took 59 ms with (32, 32,
            64), 85 ms with (40, 40, 64) and 112 ms with (48, 48, 64) (scratch timing, three
            rounds); a whole step in one thread, batches made in the loop as in notebook 05's
            workers, 108-126 ms with the old defaults against 112-123 ms (three alternating
            rounds of 100 steps).
        unet_stem_stride: the U-Net's input stride (`nerffeat_lite.stage2.unet.UNet`): 2 runs it at
            half resolution, about twice as fast per step on 2 cores; in the same time, 2000 such
            steps reached correspondence accuracy 0.65 on the gadget against 0.36 for 1000
            full-resolution steps (`benchmarks/stage2.py`).
        unet_dtype: the U-Net's compute precision (`nerffeat_lite.stage2.unet.UNet`): ``"auto"``
        (the
            default) becomes ``"bfloat16"`` where the CPU computes it in hardware and
            ``"float32"`` elsewhere (`nerffeat_lite.stage2.unet.native_bfloat16`), so the
            configuration
            records what was trained. On a Xeon with AMX bfloat16 measured as good and faster on
            the gadget (`benchmarks/stage2.py --steps 1000 --set unet_dtype=...`, the two run
            side by side): accuracy / IoU 0.610 / 0.769 vs 0.599 / 0.760 for float32, 1000 steps
            in 161.5 vs 195.2 s. On an AVX2-only AMD EPYC a U-Net step took 14 times as long in
            bfloat16 as in float32.
        unet_norm: the U-Net's normalisation (`nerffeat_lite.stage2.unet.UNet`), ``"batch"`` or
            ``"group"``. On the gadget, 2000 steps (`benchmarks/stage2.py --set
            unet_norm=...`): BatchNorm reached correspondence accuracy 0.871 and mask IoU 0.861
            against 0.785 / 0.794 for GroupNorm (notebook 03's earlier clean run), its steps
            about 5 % slower (a U-Net forward + backward 64-69 vs 60-65 ms, side by side).
        unet_upsample: how the U-Net's decoder doubles its maps (`nerffeat_lite.stage2.unet.UNet`):
            ``"nearest"`` or ``"bilinear"``. Nearest is as good and cheaper. On a Xeon with AMX,
            full profile, gadget (`benchmarks/stage2.py --seed S --set "unet_upsample='...'"`),
            seeds 0 / 1 / 2: accuracy 0.903 / 0.896 / 0.909 and mask IoU 0.960 / 0.958 / 0.956
            against bilinear's 0.905 / 0.882 / 0.916 and 0.961 / 0.955 / 0.957; ADD clean /
            occluded with the mask head's masks (`benchmarks/inference_variants.py --seed S
            --variant ""`) 0.97-0.95-0.97 / 0.85-0.85-0.80 against 0.97-0.93-1.00 /
            0.80-0.85-0.85. Seed 0 run after bilinear on the same machine: 170.9 against 184.2 s
            of stage 2; a whole step on batches made beforehand 66.4 against 72.9 ms
            (`benchmarks/stage2_step.py --threads 2 --rounds 8`).
        unet_bottleneck_dilation: dilation of the convolutions of the U-Net's deepest level
            (`nerffeat_lite.stage2.unet.UNet`): 1 is the plain U-Net; the full-resolution preset
            (`nerffeat_lite.config.full_resolution_stage2`) uses 4 and says why.
        siren_width, siren_layers, siren_omega0: feature field (the paper's code: 256, 2, 30;
            omega0 = 10 gives smoother initial features that a CNN learns faster: measured
            correspondence accuracy 0.27 vs 0.19 after 600 steps on the gadget). Width 128
            instead of 256 gave the same gadget accuracy (0.872 vs 0.873, IoU 0.877 vs 0.892,
            seed 0, (32, 32, 64)) and its forward + backward pass on a step's 2560 points took
            10 instead of 27-36 ms (one thread): the time the wider U-Net spends.
        lr_cnn, lr_field: peak learning rates of the U-Net and of the feature field.
        warmup_steps: linear warm-up of both learning rates.
        lr_final_factor: after warm-up the rates decay exponentially to this fraction. 0.3
            measured best on the gadget (`benchmarks/stage2.py --set lr_final_factor=...`, 2000
            steps, one run each): held-out accuracy 0.52 / 0.61 / 0.54 / 0.57 and IoU 0.71 /
            0.73 / 0.73 / 0.73 at 0.1 / 0.3 / 0.5 / 1.0 (doubling ``lr_cnn`` instead: 0.50).
        mask_weight: weight of the mask loss (`nerffeat_lite.stage2.mask_loss.mask_loss`).
        mask_dice: weight of the soft Dice term in the mask loss, beside its BCE. On the gadget
            (`benchmarks/stage2.py --set ...`, 1600 steps, one run each) held-out accuracy / IoU
            were 0.829 / 0.849 with BCE alone, 0.817 / 0.889 with Dice 1 and 0.759 / 0.912 with
            Dice 3; ``mask_weight`` 4 instead gave 0.744 / 0.918: the mask head shares the U-Net's
            finest channels with the features, and what it gains they lose. Also tried, with BCE
            alone: a full-resolution refiner of the mask logit seeing the image (three 3x3
            convolutions, 16 channels) 0.830 / 0.854; with Dice 1, a mask branch of its own
            (3x3 convolution, 16 channels, ReLU, 1x1) 0.788 / 0.880.
        key_noise: std of Gaussian noise added to the NeRF features in training (SurfEmb, the
            paper's code: 1e-3).
        surface_samples: samples per ray when the surface points are computed.
        backgrounds: procedural backgrounds in the augmentation bank.
        background_context: each bank background is a crop-sized window of one drawn on a canvas
            this many crop sides wide (`nerffeat_lite.stage2.augment.background_bank`), so its
            clutter
            has the scale it has around the object in the images (data_synth's 160 px wide
            images hold crops of about 64 px). On the gadget (`benchmarks/stage2.py --seed S
            --set background_context=...`, one run per seed) held-out accuracy / IoU were
            0.870 / 0.882 (seed 0) and 0.854 / 0.886 (seed 1) with 1 (backgrounds drawn whole at
            the crop size), 0.873 / 0.892 and 0.863 / 0.896 with 2.5; 256 backgrounds instead of
            64 (seed 0, 2.5) gave 0.852 / 0.879.
        augment: augmentation settings.
    """

    crop_size: int = 64
    steps: int = 1600
    max_seconds: float = 900.0
    batch_images: int = 8
    positives_per_image: int = 256
    negatives: int = 512
    feature_dim: int = 12
    unet_widths: tuple[int, ...] = (40, 40, 64)
    unet_stem_stride: int = 2
    unet_dtype: str = "auto"
    unet_norm: str = "batch"
    unet_upsample: str = "nearest"
    unet_bottleneck_dilation: int = 1
    siren_width: int = 128
    siren_layers: int = 2
    siren_omega0: float = 10.0
    lr_cnn: float = 2e-3
    lr_field: float = 1e-3
    warmup_steps: int = 50
    lr_final_factor: float = 0.3
    mask_weight: float = 1.0
    mask_dice: float = 1.0
    key_noise: float = 1e-3
    surface_samples: int = 64
    backgrounds: int = 64
    background_context: float = 2.5
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def __post_init__(self) -> None:
        counts = (self.steps, self.batch_images, self.positives_per_image, self.negatives)
        if min(counts) < 1 or self.crop_size < 8:
            raise ValueError(
                "steps, batch_images, positives_per_image, negatives must be >= 1 and "
                f"crop_size >= 8, got {counts} and {self.crop_size}"
            )
        if self.unet_dtype == "auto":
            dtype = "bfloat16" if native_bfloat16() else "float32"
            object.__setattr__(self, "unet_dtype", dtype)
        if self.unet_dtype not in COMPUTE_DTYPES:
            raise ValueError(
                f"unet_dtype must be 'auto' or one of {COMPUTE_DTYPES}, got {self.unet_dtype!r}"
            )
        if self.unet_norm not in NORMS:
            raise ValueError(f"unet_norm must be one of {NORMS}, got {self.unet_norm!r}")
        if self.unet_bottleneck_dilation < 1:
            raise ValueError(
                f"unet_bottleneck_dilation must be >= 1, got {self.unet_bottleneck_dilation}"
            )
        if self.unet_upsample not in UPSAMPLINGS:
            raise ValueError(
                f"unet_upsample must be one of {UPSAMPLINGS}, got {self.unet_upsample!r}"
            )
        if self.mask_weight < 0 or self.mask_dice < 0:
            raise ValueError(
                f"mask_weight and mask_dice must be >= 0, got {self.mask_weight}, {self.mask_dice}"
            )
        if self.max_seconds <= 0 or self.warmup_steps < 0:
            raise ValueError("max_seconds must be positive and warmup_steps non-negative")
        if not self.background_context >= 1.0:
            raise ValueError(f"background_context must be >= 1, got {self.background_context}")
        if isinstance(self.augment, dict):  # rebuilt from a checkpoint
            object.__setattr__(self, "augment", AugmentConfig(**self.augment))
        object.__setattr__(self, "unet_widths", tuple(self.unet_widths))

    def learning_rate_factor(self, step: int) -> float:
        """Multiplier of the peak learning rates at ``step`` (1-based)."""
        if step <= self.warmup_steps:
            return step / self.warmup_steps
        progress = (step - self.warmup_steps) / max(1, self.steps - self.warmup_steps)
        return self.lr_final_factor**progress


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
    """A freshly initialised U-Net with the configuration's ``unet_*`` settings and
    ``output_features`` output channels besides the mask logit (stage 2: ``feature_dim``; the
    regression baseline, `nerffeat_lite.baselines.regression`: 3 coordinates)."""
    return UNet(
        output_features,
        config.unet_widths,
        config.unet_stem_stride,
        config.unet_dtype,
        config.unet_norm,
        config.unet_upsample,
        config.unet_bottleneck_dilation,
    )


def _initial_model(stage1: Stage1Model, config: Stage2Config) -> Stage2Model:
    return Stage2Model(
        stage1=stage1,
        feature_field=SirenField(
            config.feature_dim, config.siren_width, config.siren_layers, config.siren_omega0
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
    107.5 ms in two threads with the batches made in the loop (`benchmarks/prefetch.py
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
