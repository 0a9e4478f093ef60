"""Stage-2 settings: the U-Net, the feature field, the losses and the schedule.

Presets are in `nerffeat_lite.config`; each measured default is explained, with the comparison
behind it, in ``docs/decisions.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from nerffeat_lite.stage2.augment import AugmentConfig
from nerffeat_lite.stage2.unet import COMPUTE_DTYPES, NORMS, UPSAMPLINGS, native_bfloat16

__all__ = ["FeatureFieldConfig", "Stage2Config", "UNetConfig"]


@dataclass(frozen=True)
class UNetConfig:
    """The U-Net (`nerffeat_lite.stage2.unet.UNet`): image crop in, features + mask logit out.

    Attributes:
        widths: channels per level, finest first (default (40, 40, 64)); the finest level feeds
            the head.
        stem_stride: input stride (default 2: the U-Net runs at half the crop's resolution and
            upsamples its outputs; 1: full resolution).
        dtype: compute precision, ``"auto"`` (default: bfloat16 where the CPU computes it in
            hardware, else float32), ``"bfloat16"`` or ``"float32"``; ``"auto"`` is resolved
            when the settings are made.
        norm: normalisation, ``"batch"`` (default; trains faster here) or ``"group"``.
        upsample: how the decoder doubles its maps, ``"nearest"`` (default) or ``"bilinear"``.
        bottleneck_dilation: dilation of the deepest level's convolutions (default 1, the plain
            U-Net; the full-resolution preset uses 4 for a wider receptive field).
    """

    widths: tuple[int, ...] = (40, 40, 64)
    stem_stride: int = 2
    dtype: str = "auto"
    norm: str = "batch"
    upsample: str = "nearest"
    bottleneck_dilation: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "widths", tuple(self.widths))
        if not self.widths or min(self.widths) < 1:
            raise ValueError(f"UNetConfig.widths must be positive, got {self.widths}")
        if self.dtype == "auto":
            object.__setattr__(self, "dtype", "bfloat16" if native_bfloat16() else "float32")
        if self.dtype not in COMPUTE_DTYPES:
            raise ValueError(
                f"UNetConfig.dtype must be 'auto' or one of {COMPUTE_DTYPES}, got {self.dtype!r}"
            )
        if self.norm not in NORMS:
            raise ValueError(f"UNetConfig.norm must be one of {NORMS}, got {self.norm!r}")
        if self.upsample not in UPSAMPLINGS:
            raise ValueError(
                f"UNetConfig.upsample must be one of {UPSAMPLINGS}, got {self.upsample!r}"
            )
        if self.bottleneck_dilation < 1:
            raise ValueError(
                f"UNetConfig.bottleneck_dilation must be >= 1, got {self.bottleneck_dilation}"
            )


@dataclass(frozen=True)
class FeatureFieldConfig:
    """The SIREN feature field (`nerffeat_lite.fields.siren.SirenField`).

    Attributes:
        width: hidden units per layer (default 128; the paper's code: 256, as accurate here and
            slower).
        layers: hidden layers (default 2, as the paper's code).
        omega0: frequency of the first layer (default 10; the paper's code: 30, whose rougher
            initial features a CNN learns more slowly).
    """

    width: int = 128
    layers: int = 2
    omega0: float = 10.0

    def __post_init__(self) -> None:
        if self.width < 1 or self.layers < 1 or not self.omega0 > 0:
            raise ValueError(
                "FeatureFieldConfig.width and layers must be >= 1 and omega0 positive, got "
                f"{self.width}, {self.layers}, {self.omega0}"
            )


@dataclass(frozen=True)
class Stage2Config:
    """Stage-2 settings.

    Attributes:
        crop_size: side of the square crops the CNN sees, pixels (default 64).
        steps: optimisation steps (default 1600; the schedules follow them).
        max_seconds: wall-clock limit of the training, seconds (default 900).
        batch_images: training views per step (default 8).
        positives_per_image: pixels per view whose surface point is the positive (default 256).
        negatives: surface points drawn from all training views as negatives, shared by the
            batch's images (default 512).
        feature_dim: feature channels of the U-Net and the feature field (default 12).
        unet: `UNetConfig`. feature_field: `FeatureFieldConfig`. augment: `AugmentConfig`.
        lr_cnn, lr_field: peak learning rates of the U-Net and of the feature field (defaults
            2e-3 and 1e-3; the paper's 3e-4 and 3e-5 are for 60k steps).
        warmup_steps: linear warm-up of both learning rates (default 50).
        lr_final_factor: after warm-up the rates decay exponentially to this fraction (0.3).
        mask_weight: weight of the mask loss (`nerffeat_lite.stage2.mask_loss`; default 1).
        mask_dice: weight of the soft Dice term in the mask loss, beside its BCE (default 1).
        key_noise: std of Gaussian noise on the NeRF features in training (default 1e-3, as
            SurfEmb and the paper's code).
        surface_samples: samples per ray when the surface points are computed (default 64).
        backgrounds: procedural backgrounds in the augmentation bank (default 64).
        background_context: each bank background is a crop-sized window of one drawn on a canvas
            this many crop sides wide (default 2.5), so its clutter has the scale it has around
            the object in the images.
    """

    crop_size: int = 64
    steps: int = 1600
    max_seconds: float = 900.0
    batch_images: int = 8
    positives_per_image: int = 256
    negatives: int = 512
    feature_dim: int = 12
    unet: UNetConfig = field(default_factory=UNetConfig)
    feature_field: FeatureFieldConfig = field(default_factory=FeatureFieldConfig)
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
        if self.mask_weight < 0 or self.mask_dice < 0:
            raise ValueError(
                f"mask_weight and mask_dice must be >= 0, got {self.mask_weight}, {self.mask_dice}"
            )
        if self.max_seconds <= 0 or self.warmup_steps < 0:
            raise ValueError("max_seconds must be positive and warmup_steps non-negative")
        if not self.background_context >= 1.0:
            raise ValueError(f"background_context must be >= 1, got {self.background_context}")

    def learning_rate_factor(self, step: int) -> float:
        """Multiplier of the peak learning rates at ``step`` (1-based)."""
        if step <= self.warmup_steps:
            return step / self.warmup_steps
        progress = (step - self.warmup_steps) / max(1, self.steps - self.warmup_steps)
        return self.lr_final_factor**progress
