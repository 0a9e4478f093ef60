"""Run configuration: plain dataclasses with a ``quick`` (CI) and a ``full`` (users) preset.

The notebooks and the command line read the same presets. An experiment is a one-line change::

    config = preset("full")
    config = dataclasses.replace(config, render=dataclasses.replace(config.render, n_samples=256))
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from data_synth import SynthConfig
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.stage1.train import Stage1Config
from nerffeat_lite.stage2.config import Stage2Config, UNetConfig
from nerffeat_lite.stage2.unet import native_bfloat16

__all__ = [
    "PROFILE_ENV",
    "PROFILES",
    "CorrespondenceGate",
    "PoseGate",
    "QualityGate",
    "RenderConfig",
    "SeriesConfig",
    "from_environment",
    "STAGE2_VARIANTS",
    "full_stage2",
    "full_stage2_variant",
    "preset",
]

PROFILE_ENV = "NERFFEAT_PROFILE"
PROFILES = ("quick", "full")
STAGE2_VARIANTS = ("full-resolution", "half-resolution")
"""The full profile's stage-2 variants (`full_stage2`)."""


@dataclass(frozen=True)
class RenderConfig:
    """How images are rendered from a field.

    Attributes:
        n_samples: samples per ray.
        preview_width: width in pixels of demonstration renders (height follows 4:3).
    """

    n_samples: int = 128
    preview_width: int = 160

    def __post_init__(self) -> None:
        if self.n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {self.n_samples}")
        if self.preview_width < 8 or self.preview_width % 4:
            raise ValueError(
                f"preview_width must be a multiple of 4 >= 8, got {self.preview_width}"
            )

    @property
    def preview_height(self) -> int:
        """Height of demonstration renders (4:3)."""
        return self.preview_width * 3 // 4


@dataclass(frozen=True)
class QualityGate:
    """Held-out quality a notebook asserts.

    Attributes:
        psnr: minimum PSNR in dB.
        iou: minimum mask IoU.
    """

    psnr: float
    iou: float


@dataclass(frozen=True)
class CorrespondenceGate:
    """Held-out stage-2 quality a notebook asserts.

    Attributes:
        accuracy: minimum correspondence accuracy (matches within 0.1 diameter).
        iou: minimum mask-head IoU.
    """

    accuracy: float
    iou: float


@dataclass(frozen=True)
class PoseGate:
    """Pose recalls a notebook asserts.

    Attributes:
        add_clean: minimum ADD recall (0.1 d) on clean test views, predicted masks (None: not
            gated, for a profile whose stage 2 is too short to give poses).
        adds_clean_gt_mask: minimum ADD-S recall on clean test views with the dataset's masks.
    """

    add_clean: float | None
    adds_clean_gt_mask: float


@dataclass(frozen=True)
class RecallGate:
    """ADD-S recalls (0.1 d, clean test views) a notebook asserts; None: not gated, for a
    profile whose short training gives no poses on these rows.

    Attributes:
        adds_clean: minimum with the predicted masks.
        adds_clean_gt_mask: minimum with the dataset's masks.
    """

    adds_clean: float | None
    adds_clean_gt_mask: float | None


@dataclass(frozen=True)
class SeriesConfig:
    """Everything one run of the series depends on.

    Attributes:
        profile: ``"quick"`` or ``"full"`` (informative; the fields below are what matter).
        stage2_variant: which stage 2 the full profile resolved to (`STAGE2_VARIANTS`), None
            for the other profiles.
        data: the synthetic dataset (identical in both profiles, so caches are shared).
        render: rendering settings. stage1, stage2, inference: the three stages' settings.
        stage1_gate, stage2_gate, inference_gate: what notebooks 02, 03 and 04 assert on
            held-out views: regression floors under the targets that `benchmarks.targets`
            measures (notebook 03 also asserts that training beats the untrained networks).
        stage1_comparison_seconds: wall-time budget of notebook 02's grid vs MLP comparison.
        stage1_objects: the objects notebook 02 fits and gates.
        symmetry_objects: the symmetric objects notebook 05 trains.
        symmetry_steps: stage-2 steps of notebook 05's NeRF-Feat rows for ``symmetry_objects``
            (the ring's only with the plain U-Net; the regression baseline trains half of
            ``stage2.steps``); None keeps ``stage2.steps``. The full profile triples them:
            shading is the texture-less objects' only cue.
        symmetry_gate: the recalls notebook 05 asserts for them (None: no floor); the gadget's
            row is held to ``inference_gate`` there, as in notebook 04.
        symmetry_any_gate: the fraction of a symmetric object's matches that must lie on *some*
            symmetric copy of the true point (`nerffeat_lite.evaluation.symmetry_bias`), and
            above the regression baseline's.
        ablation_views, ablation_mask_errors: training-view counts and segmentation errors of
            notebook 06's rows; ablation_gate: the recalls those rows must keep.
        seed: the run's seed for everything random outside the dataset.
    """

    profile: str = "full"
    stage2_variant: str | None = None
    data: SynthConfig = field(default_factory=SynthConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    stage1: Stage1Config = field(default_factory=Stage1Config)
    stage1_gate: QualityGate = field(default_factory=lambda: QualityGate(psnr=26.0, iou=0.95))
    stage1_comparison_seconds: float = 30.0
    stage1_objects: tuple[str, ...] = ("gadget", "brick", "ring")
    stage2: Stage2Config = field(default_factory=Stage2Config)
    stage2_gate: CorrespondenceGate = field(
        default_factory=lambda: CorrespondenceGate(accuracy=0.65, iou=0.75)
    )
    inference: InferenceConfig = field(default_factory=InferenceConfig)
    inference_gate: PoseGate = field(
        default_factory=lambda: PoseGate(add_clean=0.1, adds_clean_gt_mask=0.5)
    )
    symmetry_objects: tuple[str, ...] = ("brick", "ring")
    symmetry_steps: int | None = None
    symmetry_gate: RecallGate = field(
        default_factory=lambda: RecallGate(adds_clean=None, adds_clean_gt_mask=None)
    )
    symmetry_any_gate: float | None = 0.1
    ablation_views: tuple[int, ...] = (12, 50)
    ablation_mask_errors: tuple[str, ...] = ("eroded", "dilated", "holes")
    ablation_gate: RecallGate = field(
        default_factory=lambda: RecallGate(adds_clean=None, adds_clean_gt_mask=0.3)
    )
    seed: int = 0

    def __post_init__(self) -> None:
        if self.stage2_variant is not None and self.stage2_variant not in STAGE2_VARIANTS:
            raise ValueError(
                f"stage2_variant must be one of {STAGE2_VARIANTS} or None, got "
                f"{self.stage2_variant!r}"
            )
        if self.symmetry_steps is not None and self.symmetry_steps < 1:
            raise ValueError(f"symmetry_steps must be >= 1 or None, got {self.symmetry_steps}")


def full_stage2_variant() -> str:
    """The full profile's stage 2 on this machine: ``"full-resolution"`` where the CPU computes
    bfloat16 in hardware (`nerffeat_lite.stage2.unet.native_bfloat16`), else
    ``"half-resolution"``."""
    return "full-resolution" if native_bfloat16() else "half-resolution"


def full_stage2(variant: str | None = None) -> Stage2Config:
    """The full profile's stage 2, by name (`STAGE2_VARIANTS`; None: `full_stage2_variant`).

    ``"full-resolution"``: the U-Net at the crop's full resolution, widths (32, 48, 96), its
    deepest level's convolutions dilated 4 times, 2400 steps, Dice weight 1.5; it meets the
    3-minute target on 2 cores only where bfloat16 runs in hardware. ``"half-resolution"``: the
    `Stage2Config` defaults (a strided first convolution, widths (40, 40, 64), 1600 steps), which
    stay within the time where bfloat16 is emulated; their mask IoU is lower (0.90-0.91 against
    0.95-0.96). The comparisons behind both are in ``docs/decisions.md``.

    Raises:
        ValueError: for a name not in `STAGE2_VARIANTS`.
    """
    variant = full_stage2_variant() if variant is None else variant
    if variant == "half-resolution":
        return Stage2Config()
    if variant == "full-resolution":
        return Stage2Config(
            steps=2400,
            unet=UNetConfig(widths=(32, 48, 96), stem_stride=1, bottleneck_dilation=4),
            mask_dice=1.5,
        )
    raise ValueError(f"stage 2 variant must be one of {STAGE2_VARIANTS}, got {variant!r}")


def preset(name: str, stage2: str | None = None) -> SeriesConfig:
    """The ``quick`` or ``full`` configuration.

    Args:
        name: profile name.
        stage2: the full profile's stage-2 variant (`STAGE2_VARIANTS`); None picks the one this
            CPU runs fast (`full_stage2_variant`), recorded in ``stage2_variant``.

    Returns:
        The preset; ``quick`` keeps every gate meaningful with smaller counts and does not depend
        on the CPU.
    """
    if name == "full":
        variant = full_stage2_variant() if stage2 is None else stage2
        settings = full_stage2(variant)
        return SeriesConfig(
            profile="full",
            stage2_variant=variant,
            stage2=settings,
            symmetry_steps=3 * settings.steps,
        )
    if stage2 is not None:
        raise ValueError(f"only the full profile has stage-2 variants, not {name!r}")
    if name == "quick":
        return SeriesConfig(
            profile="quick",
            render=RenderConfig(n_samples=64, preview_width=80),
            stage1=Stage1Config(steps=250, coarse_resolution=32, grid_resolution=64),
            stage1_gate=QualityGate(psnr=22.0, iou=0.93),
            stage1_comparison_seconds=4.0,
            stage1_objects=("gadget",),
            # Fewer steps and a narrower U-Net: notebooks 05 and 06 stay within 3 minutes.
            stage2=Stage2Config(steps=200, warmup_steps=20, unet=UNetConfig(widths=(32, 32, 64))),
            # IoU on crops centred on the object: lower since the wider default augmentation
            # (nerffeat_lite.stage2.augment.AugmentConfig), which raised the whole-image mask IoU.
            stage2_gate=CorrespondenceGate(accuracy=0.08, iou=0.45),
            inference_gate=PoseGate(add_clean=None, adds_clean_gt_mask=0.1),
            symmetry_objects=("brick",),
            symmetry_gate=RecallGate(adds_clean=None, adds_clean_gt_mask=None),
            symmetry_any_gate=None,
            ablation_views=(12,),
            ablation_mask_errors=("holes",),
            ablation_gate=RecallGate(adds_clean=None, adds_clean_gt_mask=None),
        )
    raise ValueError(f"unknown profile {name!r}; expected one of {', '.join(PROFILES)}")


def from_environment(default: str = "full") -> SeriesConfig:
    """The preset named by the ``NERFFEAT_PROFILE`` environment variable (``default`` if unset)."""
    return preset(os.environ.get(PROFILE_ENV, default))
