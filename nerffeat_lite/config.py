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
from nerffeat_lite.stage2.train import Stage2Config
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
    "full_resolution_stage2",
    "full_stage2",
    "preset",
]

PROFILE_ENV = "NERFFEAT_PROFILE"
PROFILES = ("quick", "full")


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
        data: the synthetic dataset (identical in both profiles, so caches are shared).
        render: rendering settings.
        stage1: stage-1 fitting.
        stage1_gate: the held-out quality notebook 02 asserts: a regression floor under the
            stage-1 target (30 dB, IoU 0.97), which `benchmarks/stage1.py` measures.
        stage1_comparison_seconds: wall-time budget of the grid vs MLP comparison.
        stage1_objects: the objects notebook 02 fits and gates.
        stage2: stage-2 training (notebook 03).
        stage2_gate: the held-out quality notebook 03 asserts: a regression floor under
            the stage-2 target (accuracy 0.80, IoU 0.95) that `benchmarks/stage2.py` measures;
            the notebook also asserts that training beats the untrained networks.
        inference: pose inference (notebook 04, the command line).
        inference_gate: the recalls notebook 04 asserts: a regression floor under the targets
            (ADD 0.95 clean, 0.70 occluded) that `benchmarks/inference.py` measures.
        symmetry_objects: the symmetric objects notebook 05 trains.
        symmetry_steps: stage-2 steps of notebook 05's rows for ``symmetry_objects``, both methods
            (NeRF-Feat and the regression baseline); None keeps ``stage2.steps``. The full profile
            triples them: shading is the texture-less objects' only cue. The brick with the dilated
            U-Net (`full_stage2`), seed 0 (`benchmarks/stage2.py --object brick --seed 0 --set
            steps=N`, then `benchmarks/inference_variants.py` with the same options; AMD EPYC with
            AVX512-BF16, 2026-12-20), on some symmetric copy of held-out views and ADD-S with
            predicted / dataset masks: 2400 steps 0.482, 0.38 / 0.40; 4800 0.692, 0.68 / 0.57; 7200
            0.860, **0.80 / 0.85** (448.6 s of stage 2 in two threads). With the plain U-Net and
            2400 steps the ring's training failed on some seeds. Ring ADD-S on clean views,
            predicted / dataset masks, seeds 0 / 1 / 2, plain U-Net (`benchmarks/stage2.py --object
            ring --seed S [--set steps=4800]`, then `benchmarks/inference_variants.py --object ring
            --seed S --variant "" [--set steps=4800]`; 2026-12-19): 2400 steps 0.07 / 0.10, 0.80 /
            0.88, 0.93 / 0.88; 4800 steps 0.85 / 0.80, 0.90 / 0.93, 0.85 / 0.80. The brick with the
            plain U-Net (Xeon, 2026-12-18): 0.20 / 0.12 and 0.42 / 0.45.
        symmetry_gate: the recalls notebook 05 asserts for them (a floor under the target,
            ADD-S 0.90 on clean views with predicted masks); the asymmetric gadget's row is
            held to ``inference_gate`` there, as in notebook 04. None in both profiles: the
            texture-less objects give few poses yet (full profile, 2026-12-19, 4800 steps: brick
            and ring ADD-S 0.42 and 0.80 with the mask head's masks).
        symmetry_any_gate: the fraction of a symmetric object's matches that must lie on *some*
            symmetric copy of the true point (`nerffeat_lite.evaluation.symmetry_bias`), and above
            the
            regression baseline's (full, 2026-12-19: brick 0.52 vs 0.05, ring 0.99 vs 0.00).
        ablation_views: training-view counts of notebook 06's rows.
        ablation_mask_errors: segmentation errors of notebook 06's rows.
        ablation_gate: the recalls notebook 06's view and mask rows must keep (its reference
            row is held to ``inference_gate``).
        seed: the run's seed for everything random outside the dataset.
    """

    profile: str = "full"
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
        if self.symmetry_steps is not None and self.symmetry_steps < 1:
            raise ValueError(f"symmetry_steps must be >= 1 or None, got {self.symmetry_steps}")


def full_stage2() -> Stage2Config:
    """The full profile's stage 2 on this machine's CPU: a full-resolution U-Net where the CPU
    trains one within the 3-minute target on 2 cores, the half-resolution defaults elsewhere.

    Where the CPU computes bfloat16 in hardware (`nerffeat_lite.stage2.unet.native_bfloat16`; the
    U-Net then runs in it, ``unet_dtype="auto"``), the U-Net runs at the crop's full resolution
    (``unet_stem_stride=1``), with widths (32, 48, 96), for 2400 steps, its mask loss's Dice term
    weighted 1.5 (``mask_dice``). On 2 cores of an Intel
    Xeon with AMX (2026-12-18, `benchmarks/stage2.py --steps N --set ...`, one run each, gadget):
    the half-resolution default (`Stage2Config`) reached accuracy / mask IoU 0.881 / 0.901 in
    80 s (0.931 / 0.931 with 3200 steps in 181 s, (64, 64, 128) 0.917 / 0.919 in 85 s, (128,
    128, 256) 0.941 / 0.935 in 145 s); full resolution with (40, 40, 64) 0.887 / 0.943 in
    137 s, with (32, 48, 96) 0.900 / 0.940 after 2000 steps (125 s) and **0.921 / 0.954** after
    2400 (152 s; seed 1: 0.883 / 0.943 in 154 s). The half-resolution mask's errors lie along the
    outline, where the full-resolution map is sharper (`benchmarks/mask_errors.py`, 40 clean test
    crops: 158 wrong pixels per crop, 75 % within 2 px of the outline, against 71 and 83 %).
    The Dice weight trades the mask against the features, which share the U-Net's finest
    channels. Seeds 0 / 1 / 2 (`benchmarks/stage2.py --seed S --set mask_dice=W`, then
    `benchmarks/inference_variants.py --seed S --set mask_dice=W --variant ""`), accuracy; mask
    IoU (largest component); ADD clean / occluded with the mask head's masks:

    ====  =====================  =====================  ==========================
    Dice  accuracy               IoU                    ADD clean / occluded
    ====  =====================  =====================  ==========================
    1     0.921 / 0.883 / 0.917  0.957 / 0.950 / 0.952  1.00 / 0.88 / 1.00, 0.95 / 0.90 / 0.85
    1.5   0.905 / 0.882 / 0.916  0.961 / 0.955 / 0.957  0.97 / 0.93 / 1.00, 0.80 / 0.85 / 0.85
    2     0.900 / 0.870 / 0.895  0.964 / 0.959 / 0.958  0.97 / 0.90 / 0.97, 0.70 / 0.80 / 0.80
    ====  =====================  =====================  ==========================

    1.5 keeps the IoU target on every seed with a margin and costs occluded poses that stay
    above their target (0.70); 2 costs twice as many. These models upsampled bilinearly in the
    U-Net's decoder; the nearest-neighbour decoder used since is as good and 7 % faster
    (`nerffeat_lite.stage2.train.Stage2Config.unet_upsample`).

    Its deepest level's two convolutions are dilated 4 times (``unet_bottleneck_dilation``),
    which widens its receptive field at the same cost: a pixel on the brick's uniformly shaded
    faces must be placed from its distance to the edges, beyond the plain U-Net's reach. On 2
    cores of an AMD EPYC with AVX512-BF16 (Zen 4; 2026-12-19 and 20, `benchmarks/stage2.py
    --object O --seed S [--set steps=N]`, then `benchmarks/inference_variants.py --object O
    --seed S --variant "" [--set steps=N]`; d = 2, the brick's seed 1, the ring's seed 0 and the
    gadget with d = 4 were measured in a scratch copy of this code), share of held-out pixels
    matched on some symmetric copy of the true point, and ADD-S on clean views with the mask
    head's / the dataset's masks:

    ==================  =========================  ==================================
    run                 d = 1                      d = 4
    ==================  =========================  ==================================
    brick, 2400 steps   0.323 (d = 2: 0.392)       0.482, ADD-S 0.38 / 0.40 (d = 8: 0.274)
    brick seed 1        0.275                      0.423
    brick, 4800 steps   (not run)                  0.692, ADD-S 0.68 / 0.57
    notebook 05 brick   0.52, ADD-S 0.42 / 0.53    **0.78, ADD-S 0.62 / 0.68**
    ring, 2400 steps,   ADD-S 0.07 / 0.10,         ADD-S 0.88 / 0.88, 0.72 / 0.72,
    seeds 0 / 1 / 2     0.80 / 0.88, 0.93 / 0.88   0.85 / 0.93
    ring seed 1, 4800   ADD-S 0.90 / 0.93          ADD-S 0.82 / 0.80
    ==================  =========================  ==================================

    The notebook 05 row is its 4800-step brick (one-thread training, the series' clean test
    views; the tenth and eleventh sessions' runs). So the brick gains clearly and the ring stays
    within RANSAC's ±0.1, its seed 0's failed 2400-step training recovering. d = 8 fails, likely
    because most of its taps fall in the zero padding of the deepest level's 16 px map. Two
    variants scored like d = 4 on the brick (2400 steps, scratch copy): d = 2 on the
    second-deepest level as well (0.489, ADD-S 0.30 / 0.38) and d = 2 then 4 in the deepest
    block (0.509, ADD-S 0.30 / 0.38). The gadget is about neutral: accuracy 0.890 / 0.896 /
    0.899 and IoU 0.962 / 0.953 / 0.962 on seeds 0 / 1 / 2 against 0.916 / 0.896 / 0.906 and
    0.957 / 0.954 / 0.959. The dilation adds no weights, and a U-Net step (forward and backward,
    batch 8, bfloat16, two threads) took 36.7 ms against 36.8 ms without it.

    Where bfloat16 is emulated, it is slow, a full-resolution U-Net step costs about 2.3 times
    a half-resolution one in float32 (92 against 41 ms for a forward and backward pass of batch
    8 on that Xeon), and the half-resolution `Stage2Config` defaults are kept: 1600 steps took
    124-203 s of training on 2 AMD EPYC (Zen 1) cores, accuracy / IoU 0.908 / 0.911.
    """
    return full_resolution_stage2() if native_bfloat16() else Stage2Config()


def full_resolution_stage2() -> Stage2Config:
    """`full_stage2`'s choice where bfloat16 is native: the full-resolution U-Net (32, 48, 96)
    with its deepest level's convolutions dilated 4 times, 2400 steps, Dice weight 1.5
    (``unet_dtype="auto"`` runs it in bfloat16 there)."""
    return Stage2Config(
        steps=2400,
        unet_widths=(32, 48, 96),
        unet_stem_stride=1,
        unet_bottleneck_dilation=4,
        mask_dice=1.5,
    )


def preset(name: str) -> SeriesConfig:
    """The ``quick`` or ``full`` configuration.

    Args:
        name: profile name.

    Returns:
        The preset; ``quick`` keeps every gate meaningful with smaller counts. ``full``'s stage 2
        depends on the CPU (`full_stage2`); ``quick``'s does not.
    """
    if name == "full":
        stage2 = full_stage2()
        return SeriesConfig(profile="full", stage2=stage2, symmetry_steps=3 * stage2.steps)
    if name == "quick":
        return SeriesConfig(
            profile="quick",
            render=RenderConfig(n_samples=64, preview_width=80),
            stage1=Stage1Config(steps=250, coarse_resolution=32, grid_resolution=64),
            stage1_gate=QualityGate(psnr=22.0, iou=0.93),
            stage1_comparison_seconds=4.0,
            stage1_objects=("gadget",),
            # 200 steps and the full profile's narrower U-Net before 2026-12-18
            # (`Stage2Config.unet_widths`): the quick trainings give no poses on the symmetric
            # objects either way, and notebooks 05 and 06 missed their 3 minutes. `python -m
            # nerffeat_lite.experiments.series --profile quick --only 03 04 05 06`, empty cache, one
            # run each:
            # 300 steps, (40, 40, 64): 05 290 s, 06 208 s; (32, 32, 64): 263 / 196 s; with the
            # chance-corrected symmetry search and notebook 05's pretrained row in the full
            # profile only: 195 / 157 s; 200 steps: 163 / 126 s (in a slower phase of the
            # machine: notebook 04 took 52 ms per image, 34 the run before).
            stage2=Stage2Config(steps=200, warmup_steps=20, unet_widths=(32, 32, 64)),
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
