"""The mask head's loss: per-pixel binary cross-entropy plus a soft Dice term.

BCE alone weighs every pixel alike, and most of a crop is easy background; the soft Dice term
``1 - (2 sum(p m) + 1) / (sum(p) + sum(m) + 1)`` (``p`` the predicted probability, ``m`` the
target mask, sums over each image, the 1s keep an empty mask finite) scores the overlap itself, so
its gradient concentrates on the pixels the prediction gets wrong, most of them along the outline.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["mask_loss", "soft_dice_loss"]


def soft_dice_loss(logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ``1 - soft Dice`` of ``sigmoid(logits)`` against ``masks``.

    Args:
        logits: ``(B, H, W)`` mask logits.
        masks: ``(B, H, W)`` targets in [0, 1] (bool or float).

    Returns:
        A scalar in [0, 1), approaching 0 as the logits saturate on the mask's side of each pixel.
    """
    if logits.ndim != 3 or logits.shape != masks.shape:
        raise ValueError(
            f"logits and masks must both be (B, H, W), got {tuple(logits.shape)} and "
            f"{tuple(masks.shape)}"
        )
    probabilities = torch.sigmoid(logits)
    targets = masks.to(probabilities.dtype)
    overlap = (probabilities * targets).sum((1, 2))
    total = probabilities.sum((1, 2)) + targets.sum((1, 2))
    return (1.0 - (2.0 * overlap + 1.0) / (total + 1.0)).mean()


def mask_loss(logits: torch.Tensor, masks: torch.Tensor, dice_weight: float) -> torch.Tensor:
    """``BCE(logits, masks) + dice_weight * soft_dice_loss(logits, masks)``, shapes as
    `soft_dice_loss`."""
    bce = F.binary_cross_entropy_with_logits(logits, masks.to(logits.dtype))
    return bce + dice_weight * soft_dice_loss(logits, masks) if dice_weight else bce
