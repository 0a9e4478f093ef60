"""Training-time augmentation of stage-2 crops that keeps image, mask and tracked pixels aligned.

`Augmenter` takes square segmented crops (black outside the mask), their masks and pixels of object
points, and reports where each pixel's content ended up and whether it can still be seen:

1. Geometry (kornia ``AugmentationSequential``): ``RandomAffine`` rotation, scale and translation,
   then ``RandomErasing`` of a rectangle, refilled with a flat colour or a background (mask 0).
2. Shift-out occlusion (`shift_out`, the paper's): the band shifted off the canvas is lost.
3. A background from the bank (`background_bank`), randomly flipped, pasted behind the object.
4. Photometric, image only: ``ColorJiggle``, ``RandomGaussianBlur``, Gaussian noise of std
   ``NOISE_STD`` (drawn here: kornia's noise defaults to std 1 without clipping), clamp to [0, 1].

Conventions (kornia 0.9.2, checked in ``tests/stage2/test_augment.py``): pixels are ``(u, v) =
(column, row)`` with centres at integers, as in `nerffeat_lite.geometry.crops`; kornia's
``transform_matrix`` ``(B, 3, 3)`` maps homogeneous input pixels to output pixels and its
keypoints are neither clipped nor dropped; masks are resampled by nearest neighbour; ``visible``
reads the final mask at the nearest pixel. kornia and this module draw from torch's global
generator, so ``torch.manual_seed(s)`` before a call makes it reproducible.

Example:
    >>> aug = Augmenter(AugmentConfig(), background_bank(4, size=32, seed=0))
    >>> images = torch.zeros(2, 3, 32, 32)
    >>> masks = torch.zeros(2, 32, 32, dtype=torch.bool)
    >>> masks[:, 8:24, 8:24] = True
    >>> images[:, :, 8:24, 8:24] = 0.5
    >>> out = aug(images, masks, torch.full((2, 5, 2), 16.0))
    >>> out.images.shape, out.masks.shape, out.pixels.shape, out.visible.shape
    (torch.Size([2, 3, 32, 32]), torch.Size([2, 32, 32]), torch.Size([2, 5, 2]), torch.Size([2, 5]))
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import kornia.augmentation as KA
import numpy as np
import torch

from data_synth.backgrounds import random_background

__all__ = [
    "AugmentConfig",
    "AugmentedBatch",
    "Augmenter",
    "background_bank",
    "shift_out",
    "NOISE_STD",
]

BLUR_SIGMA = (0.1, 1.0)
BLUR_KERNEL = 5  # +-2 sigma at the largest sigma
NOISE_STD = 0.02
# Share of erased rectangles filled with one flat colour (the others get a background patch).
_FLAT_OCCLUDER_SHARE = 0.5


def _check_probability(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value}")


def _as_range(name: str, value) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair, got {value!r}") from None
    return low, high


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges and probabilities of the stage-2 augmentations; a probability of 0 disables a step.

    Attributes:
        rotation_degrees: in-plane rotation drawn uniformly from ``[-r, r]``, ``0 <= r <= 180``
            (default 180).
        scale: ``(low, high)`` isotropic scale range, ``0 < low <= high`` (default (0.6, 1.3)).
        translate: largest translation as a fraction of the side (each axis), in ``[0, 1]``
            (default 0.3). With ``scale`` it shows the U-Net the object small and off centre, as
            in the whole images where inference predicts the mask (see docs/decisions.md).
        erase_p: probability of erasing a random rectangle (image and mask) per image (0.5).
        erase_scale: ``(low, high)`` area of the rectangle as a fraction of the image,
            ``0 < low <= high <= 1`` (default (0.02, 0.15)).
        shift_out_p: probability of the shift-out occlusion per image (default 0.3).
        shift_out_max: largest shift as a fraction of the side, in ``[0, 1]`` (default 0.4); the
            shift's length is uniform in ``[0, shift_out_max]`` and its direction uniform, so
            short shifts may cut only background.
        background_p: probability of pasting a background where the augmented mask is 0 (0.9).
        jitter_p: probability of kornia ``ColorJiggle`` (default 0.8).
        jitter: its ``(brightness, contrast, saturation, hue)`` ranges: factors drawn from
            ``[1 - x, 1 + x]`` for the first three, a hue shift up to the last as a fraction of
            the colour circle (``0 <= x``, hue ``<= 0.5``). The default, (0.2, 0.2, 0, 0), spares
            the gadget's colour-coded texture and the brick's shading (see docs/decisions.md).
        blur_p: probability of a Gaussian blur with sigma in ``BLUR_SIGMA`` (default 0.2).
        noise_p: probability of Gaussian noise of std ``NOISE_STD`` (default 0.3).
    """

    rotation_degrees: float = 180.0
    scale: tuple[float, float] = (0.6, 1.3)
    translate: float = 0.3
    erase_p: float = 0.5
    erase_scale: tuple[float, float] = (0.02, 0.15)
    shift_out_p: float = 0.3
    shift_out_max: float = 0.4
    background_p: float = 0.9
    jitter_p: float = 0.8
    jitter: tuple[float, float, float, float] = (0.2, 0.2, 0.0, 0.0)
    blur_p: float = 0.2
    noise_p: float = 0.3

    def __post_init__(self) -> None:
        scale = _as_range("scale", self.scale)
        erase_scale = _as_range("erase_scale", self.erase_scale)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "erase_scale", erase_scale)
        if not 0.0 <= self.rotation_degrees <= 180.0:
            raise ValueError(f"rotation_degrees must lie in [0, 180], got {self.rotation_degrees}")
        if not 0.0 < scale[0] <= scale[1] < math.inf:
            raise ValueError(f"scale must satisfy 0 < low <= high, got {scale}")
        if not 0.0 <= self.translate <= 1.0:
            raise ValueError(f"translate must lie in [0, 1], got {self.translate}")
        if not 0.0 < erase_scale[0] <= erase_scale[1] <= 1.0:
            raise ValueError(f"erase_scale must satisfy 0 < low <= high <= 1, got {erase_scale}")
        if not 0.0 <= self.shift_out_max <= 1.0:
            raise ValueError(f"shift_out_max must lie in [0, 1], got {self.shift_out_max}")
        message = (
            f"jitter must be (brightness, contrast, saturation, hue), finite and >= 0 with hue "
            f"<= 0.5, got {self.jitter!r}"
        )
        try:
            jitter = tuple(float(x) for x in self.jitter)
        except (TypeError, ValueError):
            raise ValueError(message) from None
        if len(jitter) != 4 or not all(0.0 <= x < math.inf for x in jitter) or jitter[3] > 0.5:
            raise ValueError(message)
        object.__setattr__(self, "jitter", jitter)
        for name in ("erase_p", "shift_out_p", "background_p", "jitter_p", "blur_p", "noise_p"):
            _check_probability(name, getattr(self, name))


@dataclass
class AugmentedBatch:
    """One augmented batch of ``B`` crops with ``P`` tracked pixels each.

    Attributes:
        images: ``(B, 3, H, W)`` float in [0, 1].
        masks: ``(B, H, W)`` bool: the object still visible after the geometric transform and the
            occlusions (erasing, shift-out).
        pixels: ``(B, P, 2)`` float ``(u, v)`` (integer pixel centres): where each input pixel's
            content is now; may lie outside the image.
        visible: ``(B, P)`` bool: the pixel lies inside the image and on ``masks`` (nearest pixel).
        transform: ``(B, 3, 3)`` matrix mapping homogeneous input pixels to output pixels.
    """

    images: torch.Tensor
    masks: torch.Tensor
    pixels: torch.Tensor
    visible: torch.Tensor
    transform: torch.Tensor


def background_bank(count: int, size: int, seed: int, context: float = 1.0) -> torch.Tensor:
    """Procedural clutter backgrounds to paste behind the object.

    Each background is drawn on a square canvas ``context`` times the crop's side and a random
    crop-sized window of it is kept, so that with ``context`` about the ratio of an image's side
    to a crop's (both in source pixels) the clutter's shapes have the scale they have around the
    object in the images; ``context=1`` draws the whole background at the crop's size, with its
    shapes scaled down to it.

    Args:
        count: number of backgrounds, >= 1.
        size: side in pixels (the crop size), >= 2.
        seed: seed of the numpy generator handed to
            `data_synth.backgrounds.random_background`.
        context: canvas side over ``size``, >= 1.

    Returns:
        ``(count, 3, size, size)`` float32 in [0, 1].
    """
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    if size < 2:
        raise ValueError(f"size must be at least 2, got {size}")
    if not context >= 1.0:
        raise ValueError(f"context must be at least 1, got {context}")
    rng = np.random.default_rng(seed)
    canvas = round(size * context)
    windows = []
    for _ in range(count):
        background = random_background(rng, canvas, canvas)
        top, left = (int(c) for c in rng.integers(0, canvas - size + 1, size=2))
        windows.append(background[top : top + size, left : left + size])
    return torch.from_numpy(np.stack(windows).astype(np.float32)).permute(0, 3, 1, 2).contiguous()


def _shift_out_band(shifts: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """``(B, H, W)`` bool: pixels whose centre leaves the canvas when moved by ``shifts``."""
    u = torch.arange(width, device=shifts.device, dtype=shifts.dtype)
    v = torch.arange(height, device=shifts.device, dtype=shifts.dtype)
    u_moved = u[None, :] + shifts[:, 0:1]  # (B, W)
    v_moved = v[None, :] + shifts[:, 1:2]  # (B, H)
    lost_u = (u_moved < -0.5) | (u_moved > width - 0.5)
    lost_v = (v_moved < -0.5) | (v_moved > height - 0.5)
    return lost_v[:, :, None] | lost_u[:, None, :]


def shift_out(
    images: torch.Tensor, masks: torch.Tensor, shifts: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Shift each crop by ``shifts`` and back: whatever left the canvas is lost.

    A pixel is lost when its centre moved by the shift falls outside ``[-0.5, W - 0.5] x
    [-0.5, H - 0.5]``; for an integer shift ``(du, dv)`` with ``du > 0`` that is the band of the
    last ``du`` columns (and likewise for the other signs and rows). Pixel coordinates are
    unchanged.

    Args:
        images: ``(B, C, H, W)`` float images.
        masks: ``(B, H, W)`` bool masks.
        shifts: ``(B, 2)`` float shifts ``(du, dv)`` in pixels; ``(0, 0)`` leaves a crop intact.

    Returns:
        ``(images, masks)``: new tensors, zero image and False mask on the lost band.
    """
    if images.ndim != 4:
        raise ValueError(f"images must have shape (B, C, H, W), got {tuple(images.shape)}")
    batch, _, height, width = images.shape
    if masks.shape != (batch, height, width) or masks.dtype != torch.bool:
        raise ValueError(
            f"masks must be a bool tensor of shape {(batch, height, width)}, got "
            f"{masks.dtype} {tuple(masks.shape)}"
        )
    if shifts.shape != (batch, 2) or not shifts.is_floating_point():
        raise ValueError(
            f"shifts must be a float tensor of shape {(batch, 2)}, got "
            f"{shifts.dtype} {tuple(shifts.shape)}"
        )
    kept = ~_shift_out_band(shifts, height, width)
    return images * kept[:, None].to(images.dtype), masks & kept


def _check_inputs(images: torch.Tensor, masks: torch.Tensor, pixels: torch.Tensor) -> None:
    if not isinstance(images, torch.Tensor) or images.ndim != 4 or images.shape[1] != 3:
        shape = tuple(images.shape) if isinstance(images, torch.Tensor) else type(images).__name__
        raise ValueError(f"images must have shape (B, 3, H, W), got {shape}")
    batch, _, height, width = images.shape
    if batch < 1 or height < 2 or width < 2:
        raise ValueError(
            f"images must hold B >= 1 images of at least 2x2, got {tuple(images.shape)}"
        )
    if not images.is_floating_point():
        raise ValueError(f"images must be floating point, got {images.dtype}")
    if not bool(((images >= 0.0) & (images <= 1.0)).all()):
        raise ValueError("images must hold values in [0, 1] (no NaN)")
    if not isinstance(masks, torch.Tensor) or masks.shape != (batch, height, width):
        shape = tuple(masks.shape) if isinstance(masks, torch.Tensor) else type(masks).__name__
        raise ValueError(f"masks must have shape {(batch, height, width)}, got {shape}")
    if masks.dtype != torch.bool:
        raise ValueError(f"masks must be bool, got {masks.dtype}")
    if not isinstance(pixels, torch.Tensor) or pixels.ndim != 3 or pixels.shape[0] != batch:
        shape = tuple(pixels.shape) if isinstance(pixels, torch.Tensor) else type(pixels).__name__
        raise ValueError(f"pixels must have shape ({batch}, P, 2), got {shape}")
    if pixels.shape[2] != 2 or not pixels.is_floating_point():
        raise ValueError(
            f"pixels must be a float tensor of shape ({batch}, P, 2), got "
            f"{pixels.dtype} {tuple(pixels.shape)}"
        )
    if not bool(torch.isfinite(pixels).all()):
        raise ValueError("pixels must be finite")
    if masks.device != images.device or pixels.device != images.device:
        raise ValueError(
            f"images, masks and pixels must share a device, got {images.device}, "
            f"{masks.device}, {pixels.device}"
        )


def _random_flips(images: torch.Tensor) -> torch.Tensor:
    """Flip each ``(B, C, H, W)`` image horizontally and vertically, each with probability 1/2."""
    flip = torch.rand(2, images.shape[0], device=images.device) < 0.5
    images = torch.where(flip[0, :, None, None, None], images.flip(-1), images)
    return torch.where(flip[1, :, None, None, None], images.flip(-2), images)


class Augmenter:
    """Random geometric, occlusion, background and colour augmentation of segmented crops.

    Args:
        config: the ranges and probabilities.
        backgrounds: ``(N, 3, S, S)`` float backgrounds in [0, 1] (see `background_bank`);
            ``S`` must equal the crop side of the batches.
    """

    def __init__(self, config: AugmentConfig, backgrounds: torch.Tensor) -> None:
        if not isinstance(config, AugmentConfig):
            raise ValueError(f"config must be an AugmentConfig, got {type(config).__name__}")
        if (
            not isinstance(backgrounds, torch.Tensor)
            or backgrounds.ndim != 4
            or backgrounds.shape[0] < 1
            or backgrounds.shape[1] != 3
        ):
            shape = (
                tuple(backgrounds.shape)
                if isinstance(backgrounds, torch.Tensor)
                else type(backgrounds).__name__
            )
            raise ValueError(f"backgrounds must have shape (N >= 1, 3, S, S), got {shape}")
        if not backgrounds.is_floating_point():
            raise ValueError(f"backgrounds must be floating point, got {backgrounds.dtype}")
        if not bool(((backgrounds >= 0.0) & (backgrounds <= 1.0)).all()):
            raise ValueError("backgrounds must hold values in [0, 1] (no NaN)")
        self.config = config
        self.backgrounds = backgrounds
        geometric = [
            KA.RandomAffine(
                degrees=config.rotation_degrees,
                translate=(config.translate, config.translate),
                scale=config.scale,
                p=1.0,
            )
        ]
        self._erases = config.erase_p > 0.0
        if self._erases:
            # kornia erases the mask with 0 whatever ``value``; value=1 marks the rectangle in
            # an all-zero marker channel that rides along with the image.
            geometric.append(
                KA.RandomErasing(scale=config.erase_scale, value=1.0, p=config.erase_p)
            )
        self._geometric = KA.AugmentationSequential(
            *geometric, data_keys=["input", "mask", "keypoints"]
        )
        self._jitter = (
            KA.ColorJiggle(*config.jitter, p=config.jitter_p) if config.jitter_p > 0.0 else None
        )
        self._blur = (
            KA.RandomGaussianBlur((BLUR_KERNEL, BLUR_KERNEL), BLUR_SIGMA, p=config.blur_p)
            if config.blur_p > 0.0
            else None
        )

    def _draw_backgrounds(self, count: int, like: torch.Tensor) -> torch.Tensor:
        bank = self.backgrounds.to(device=like.device, dtype=like.dtype)
        index = torch.randint(bank.shape[0], (count,), device=like.device)
        return _random_flips(bank[index])

    def __call__(
        self, images: torch.Tensor, masks: torch.Tensor, pixels: torch.Tensor
    ) -> AugmentedBatch:
        """Augment one batch.

        Args:
            images: ``(B, 3, H, W)`` float segmented crops in [0, 1].
            masks: ``(B, H, W)`` bool object masks.
            pixels: ``(B, P, 2)`` float ``(u, v)`` pixels to track (integer pixel centres).

        Returns:
            `AugmentedBatch`.
        """
        _check_inputs(images, masks, pixels)
        batch, _, height, width = images.shape
        if self.backgrounds.shape[-2:] != (height, width):
            raise ValueError(
                f"backgrounds have shape {tuple(self.backgrounds.shape)}; their side must match "
                f"the images {tuple(images.shape)}"
            )
        config = self.config
        dtype, device = images.dtype, images.device

        # 1. Geometry (+ erasing), with a marker channel that the erasing sets to 1.
        stacked = images
        if self._erases:
            stacked = torch.cat([images, images.new_zeros(batch, 1, height, width)], dim=1)
        warped, warped_masks, moved = self._geometric(
            stacked, masks[:, None].to(dtype), pixels.to(dtype)
        )
        transform = self._geometric.transform_matrix.to(dtype)
        out = warped[:, :3]
        out_masks = warped_masks[:, 0] > 0.5
        erased = warped[:, 3] > 0.5 if self._erases else None
        if erased is not None:
            out_masks = out_masks & ~erased

        # 2. Shift-out occlusion.
        if config.shift_out_p > 0.0:
            chosen = torch.rand(batch, device=device) < config.shift_out_p
            angle = torch.rand(batch, device=device, dtype=dtype) * (2.0 * math.pi)
            length = torch.rand(batch, device=device, dtype=dtype) * config.shift_out_max
            sizes = torch.tensor([width, height], device=device, dtype=dtype)
            direction = torch.stack([torch.cos(angle), torch.sin(angle)], dim=1)
            shifts = direction * (length * chosen.to(dtype))[:, None] * sizes
            out, out_masks = shift_out(out, out_masks, shifts)

        # 3. Background behind the object.
        if config.background_p > 0.0:
            chosen = torch.rand(batch, device=device) < config.background_p
            background = self._draw_backgrounds(batch, out)
            paste = (chosen[:, None, None] & ~out_masks)[:, None]
            out = torch.where(paste, background, out)

        # Occluder in the erased rectangle: flat colour or a background patch (mask stays 0).
        if erased is not None:
            flat = torch.rand(batch, device=device) < _FLAT_OCCLUDER_SHARE
            colour = torch.rand(batch, 3, 1, 1, device=device, dtype=dtype)
            occluder = torch.where(
                flat[:, None, None, None], colour, self._draw_backgrounds(batch, out)
            )
            out = torch.where(erased[:, None], occluder, out)

        # 4. Photometric, image only.
        if self._jitter is not None:
            out = self._jitter(out)
        if self._blur is not None:
            out = self._blur(out)
        if config.noise_p > 0.0:
            chosen = torch.rand(batch, device=device) < config.noise_p
            if bool(chosen.any()):
                noisy = out[chosen] + NOISE_STD * torch.randn_like(out[chosen])
                out = out.clone()
                out[chosen] = noisy
        out = out.clamp(0.0, 1.0)

        return AugmentedBatch(
            images=out,
            masks=out_masks,
            pixels=moved,
            visible=_visible(moved, out_masks),
            transform=transform,
        )


def _visible(pixels: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """``(B, P)`` bool: ``pixels (B, P, 2)`` inside the image and on ``masks (B, H, W)``."""
    batch, height, width = masks.shape
    col = torch.floor(pixels[..., 0] + 0.5).long()
    row = torch.floor(pixels[..., 1] + 0.5).long()
    inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    flat = (row.clamp(0, height - 1) * width + col.clamp(0, width - 1)).reshape(batch, -1)
    on_mask = torch.gather(masks.reshape(batch, -1), 1, flat).reshape(col.shape)
    return inside & on_mask
