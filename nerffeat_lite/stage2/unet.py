"""A small U-Net: an image crop in, per-pixel features plus one mask logit out, same resolution.

Encoder levels halve the resolution (max pooling) and double the width; the decoder upsamples
bilinearly, concatenates the encoder's map of the same level (skip connection) and convolves.
Each convolution block is ``(conv 3x3 -> norm -> ReLU) x 2``, the norm BatchNorm or GroupNorm
(``norm``). BatchNorm trains faster here (`nerffeat_lite.stage2.config.UNetConfig.norm`); it
normalises with the batch's statistics in training and with running averages in ``eval()`` mode,
so an evaluated image's output does not depend on its batch mates, and it trains with any batch
whose maps have more than one pixel (the batch-size ablation trains on one image at a time).
GroupNorm normalises each image alone in both modes. Inputs of any size are padded to a
multiple of ``2^levels`` and the output is cropped back, so odd sizes work. The network computes
in the channels-last memory layout by default (`UNet.use_channels_last`), which oneDNN's CPU
convolutions run faster; the weights and outputs are the same up to float rounding. No
pretrained weights (none are available offline; `nerffeat_lite.stage2.train.fit_stage2` can start
from another object's trained U-Net); the paper's U-Net has a ResNet-18 encoder and sees 224 px
crops, this one is sized for 64-96 px crops on a CPU.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = [
    "COMPUTE_DTYPES",
    "NORMS",
    "UPSAMPLINGS",
    "FirstBatchNorm2d",
    "UNet",
    "native_bfloat16",
    "runnable_dtype",
]

COMPUTE_DTYPES = ("float32", "bfloat16")
NORMS = ("batch", "group")
UPSAMPLINGS = ("bilinear", "nearest")


def native_bfloat16() -> bool:
    """Whether this CPU computes bfloat16 in hardware (AVX512-BF16 or AMX tiles).

    Elsewhere bfloat16 is emulated and about ten times slower than float32
    (`benchmarks.speed.unet_dtype` times both on this CPU).
    """
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def runnable_dtype(compute_dtype: str) -> str:
    """The compute dtype to run a network recorded with ``compute_dtype`` on this machine:
    bfloat16 becomes float32 where it is not native (`native_bfloat16`). The weights are float32
    either way and the outputs differ by bfloat16's rounding, so this changes speed, not what
    the network computes."""
    if compute_dtype not in COMPUTE_DTYPES:
        raise ValueError(f"compute_dtype must be one of {COMPUTE_DTYPES}: {compute_dtype!r}")
    return "float32" if compute_dtype == "bfloat16" and not native_bfloat16() else compute_dtype


class FirstBatchNorm2d(torch.nn.BatchNorm2d):
    """BatchNorm whose running statistics start at the first training batch's statistics
    (momentum 1 on that batch) instead of mean 0 and variance 1, then follow the usual
    exponential average (momentum 0.1): after a short training, eval mode normalises with its
    data's statistics rather than with the initial values (after 5 steps those would still weigh
    0.9^5 = 59 %). The state dict is BatchNorm2d's."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training and int(self.num_batches_tracked) == 0:
            momentum, self.momentum = self.momentum, 1.0
            try:
                return super().forward(x)
            finally:
                self.momentum = momentum
        return super().forward(x)


def _block(
    in_channels: int, out_channels: int, norm: str, dilation: int = 1
) -> torch.nn.Sequential:
    def normalisation(channels: int) -> torch.nn.Module:
        if norm == "batch":
            return FirstBatchNorm2d(channels)
        return torch.nn.GroupNorm(min(8, channels // 4) or 1, channels)

    return torch.nn.Sequential(
        torch.nn.Conv2d(
            in_channels, out_channels, 3, padding=dilation, dilation=dilation, bias=False
        ),
        normalisation(out_channels),
        torch.nn.ReLU(inplace=True),
        torch.nn.Conv2d(
            out_channels, out_channels, 3, padding=dilation, dilation=dilation, bias=False
        ),
        normalisation(out_channels),
        torch.nn.ReLU(inplace=True),
    )


class UNet(torch.nn.Module):
    """``(B, 3, H, W)`` images in [0, 1] -> ``(B, F, H, W)`` features and ``(B, H, W)`` mask logits.

    Args:
        feature_dim: feature channels ``F`` (the paper: 12), plus one, the last: the mask logit.
        widths: channels per level, finest first; ``len(widths) - 1`` poolings.
        stem_stride: 1, or the stride of a 3x3 convolution before the first level: the U-Net
            then runs at ``1/stem_stride`` of the resolution (about ``stem_stride**2`` times
            cheaper) and its outputs are upsampled bilinearly to the input size.
        compute_dtype: ``"float32"``, or ``"bfloat16"`` to run the network under autocast
            (the convolutions, and the layers that take their outputs, in bfloat16); the
            outputs are float32 either way. bfloat16 is faster on CPUs with AMX or AVX512-BF16
            and much slower on CPUs without (`native_bfloat16`).
        norm: ``"batch"`` (BatchNorm) or ``"group"`` (GroupNorm, the default, which checkpoints
            written before this option hold); see the module docstring.
        upsample: how the decoder doubles a map's resolution before its skip connection:
            ``"bilinear"`` (the default, which checkpoints written before this option hold) or
            ``"nearest"`` (each value repeated 2 x 2; the 3x3 convolutions that follow smooth
            it). The final upsampling to the input size (``stem_stride`` > 1) stays bilinear.
            Nearest's backward pass is a sum over 2 x 2 blocks, bilinear's a scatter, so it is
            cheaper.
        bottleneck_dilation: dilation ``d`` of both 3x3 convolutions of the deepest level
            (padding ``d`` keeps the map's size): each covers ``2d + 1`` pixels for the same
            cost; 1 (the default) is the plain U-Net.

    Example:
        >>> net = UNet(feature_dim=12, widths=(8, 16))
        >>> features, mask_logits = net(torch.rand(2, 3, 33, 47))
        >>> tuple(features.shape), tuple(mask_logits.shape)
        ((2, 12, 33, 47), (2, 33, 47))
    """

    def __init__(
        self,
        feature_dim: int = 12,
        widths: tuple[int, ...] = (16, 32, 64, 128),
        stem_stride: int = 1,
        compute_dtype: str = "float32",
        norm: str = "group",
        upsample: str = "bilinear",
        bottleneck_dilation: int = 1,
    ):
        super().__init__()
        widths = tuple(int(w) for w in widths)
        if feature_dim < 1 or len(widths) < 1 or min(widths) < 1:
            raise ValueError(
                f"need feature_dim >= 1 and positive widths, got {feature_dim}, {widths}"
            )
        if stem_stride < 1:
            raise ValueError(f"stem_stride must be >= 1, got {stem_stride}")
        if compute_dtype not in COMPUTE_DTYPES:
            raise ValueError(f"compute_dtype must be one of {COMPUTE_DTYPES}: {compute_dtype!r}")
        if norm not in NORMS:
            raise ValueError(f"norm must be one of {NORMS}, got {norm!r}")
        if upsample not in UPSAMPLINGS:
            raise ValueError(f"upsample must be one of {UPSAMPLINGS}, got {upsample!r}")
        if bottleneck_dilation < 1:
            raise ValueError(f"bottleneck_dilation must be >= 1, got {bottleneck_dilation}")
        self.feature_dim, self.widths, self.stem_stride = feature_dim, widths, stem_stride
        self.compute_dtype, self.norm, self.upsample = compute_dtype, norm, upsample
        self.bottleneck_dilation = int(bottleneck_dilation)
        self.stem = (
            torch.nn.Conv2d(3, widths[0], 3, stride=stem_stride, padding=1)
            if stem_stride > 1
            else None
        )
        first_in = 3 if self.stem is None else widths[0]
        ins = (first_in,) + widths[:-1]
        dilations = (1,) * (len(widths) - 1) + (self.bottleneck_dilation,)
        self.encoder = torch.nn.ModuleList(
            _block(a, b, norm, d) for a, b, d in zip(ins, widths, dilations, strict=True)
        )
        self.decoder = torch.nn.ModuleList(
            _block(widths[i + 1] + widths[i], widths[i], norm)
            for i in reversed(range(len(widths) - 1))
        )
        self.head = torch.nn.Conv2d(widths[0], feature_dim + 1, 1)
        self.use_channels_last(True)

    def use_channels_last(self, enabled: bool) -> UNet:
        """Compute in the channels-last memory layout (``enabled``, the default) or the
        contiguous one: moves the parameters and sets the layout inputs are given. Changes
        speed, not results (beyond float rounding) or the state dict; oneDNN's CPU convolutions
        run faster channels-last (see docs/decisions.md)."""
        self.channels_last = bool(enabled)
        layout = torch.channels_last if self.channels_last else torch.contiguous_format
        return self.to(memory_format=layout)

    def config(self) -> dict:
        """Constructor arguments (for checkpoints)."""
        return {
            "feature_dim": self.feature_dim,
            "widths": list(self.widths),
            "stem_stride": self.stem_stride,
            "compute_dtype": self.compute_dtype,
            "norm": self.norm,
            "upsample": self.upsample,
            "bottleneck_dilation": self.bottleneck_dilation,
        }

    def strided_outputs(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, F + 1, H' / s, W' / s)``: the head's output before the final upsampling, at
        ``1 / stem_stride`` of the input padded to ``(H', W')`` (padding at the bottom and right
        only, so pixel coordinates of the input hold in the padded image)."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"images must have shape (B, 3, H, W), got {tuple(images.shape)}")
        height, width = images.shape[-2:]
        multiple = 2 ** (len(self.widths) - 1) * self.stem_stride
        pad_h, pad_w = -height % multiple, -width % multiple
        x = F.pad(images, (0, pad_w, 0, pad_h), mode="replicate") if pad_h or pad_w else images
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        bfloat16 = self.compute_dtype == "bfloat16"
        with torch.autocast(images.device.type, dtype=torch.bfloat16, enabled=bfloat16):
            if self.stem is not None:
                x = F.relu(self.stem(x))
            skips = []
            for level, block in enumerate(self.encoder):
                if level:
                    x = F.max_pool2d(x, 2)
                x = block(x)
                skips.append(x)
            align = False if self.upsample == "bilinear" else None  # nearest takes none
            for block, skip in zip(self.decoder, reversed(skips[:-1]), strict=True):
                x = F.interpolate(x, size=skip.shape[-2:], mode=self.upsample, align_corners=align)
                x = block(torch.cat([x, skip], dim=1))
            return self.head(x).float()

    def upsampled(self, outputs: torch.Tensor, height: int, width: int) -> torch.Tensor:
        """`strided_outputs` ``(B, C, h, w)`` -> ``(B, C, height, width)``: bilinear upsampling by
        ``stem_stride`` (``align_corners=False``), cropped to the input's size."""
        if self.stem_stride > 1:
            size = (outputs.shape[-2] * self.stem_stride, outputs.shape[-1] * self.stem_stride)
            outputs = F.interpolate(outputs, size=size, mode="bilinear", align_corners=False)
        return outputs[..., :height, :width]

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.upsampled(self.strided_outputs(images), *images.shape[-2:])
        return out[:, :-1], out[:, -1]
