"""InfoNCE between CNN pixel features and NeRF surface features (the paper's contrastive loss).

For ``P`` pixels of one image with CNN features ``F_i``, the NeRF features ``G_i`` of the surface
points behind them, and ``J`` negatives ``Z_j`` (NeRF features of surface points from all training
views), the loss is a cross-entropy that picks the positive among ``[G_i, Z_1, ..., Z_J]``:

    L = -1/P sum_i log( exp(F_i . G_i) / (exp(F_i . G_i) + sum_j exp(F_i . Z_j)) )

with raw dot products: no normalisation and no temperature, as in the paper's code and SurfEmb
(the feature norms play the role of an inverse temperature and are learned). Gradients reach both
the CNN (through ``F``) and the feature field (through ``G`` and ``Z``).
"""

from __future__ import annotations

import torch

__all__ = ["info_nce"]


def info_nce(
    queries: torch.Tensor,
    positives: torch.Tensor,
    negatives: torch.Tensor,
    weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean InfoNCE loss.

    Args:
        queries: ``(B, P, F)`` CNN features ``F_i``.
        positives: ``(B, P, F)`` NeRF features ``G_i`` of the same pixels.
        negatives: ``(B, J, F)`` per-image negatives, or ``(J, F)`` shared by the batch.
        weights: optional ``(B, P)`` non-negative weights (e.g. 0 for pixels that an
            augmentation hid); the loss is their weighted mean.

    Returns:
        Scalar loss (natural log). With all logits equal it is ``log(J + 1)``.

    Example:
        >>> q = torch.tensor([[[1.0, 0.0]]]); g = torch.tensor([[[1.0, 0.0]]])
        >>> z = torch.tensor([[0.0, 1.0]])
        >>> round(float(info_nce(q, g, z)), 4)  # -log(e / (e + 1))
        0.3133
    """
    if queries.ndim != 3 or queries.shape != positives.shape:
        raise ValueError(
            f"queries {tuple(queries.shape)} and positives {tuple(positives.shape)} must both "
            "have shape (B, P, F)"
        )
    if negatives.ndim == 2:
        negatives = negatives.expand(queries.shape[0], -1, -1)
    if (
        negatives.ndim != 3
        or negatives.shape[0] != queries.shape[0]
        or (negatives.shape[-1] != queries.shape[-1])
    ):
        raise ValueError(
            f"negatives must have shape (B={queries.shape[0]}, J, F={queries.shape[-1]}) or "
            f"(J, F), got {tuple(negatives.shape)}"
        )
    positive_logits = (queries * positives).sum(-1, keepdim=True)  # (B, P, 1)
    negative_logits = queries @ negatives.transpose(1, 2)  # (B, P, J)
    logits = torch.cat([positive_logits, negative_logits], dim=-1)
    # The positive is class 0 of each row: the loss is logsumexp(logits) - logit_0, i.e. minus
    # the log-softmax at 0, whose fused passes are a little cheaper (see docs/decisions.md).
    per_pixel = -torch.log_softmax(logits, dim=-1)[..., 0]
    if weights is None:
        return per_pixel.mean()
    if weights.shape != per_pixel.shape:
        raise ValueError(
            f"weights must have shape {tuple(per_pixel.shape)}, got {tuple(weights.shape)}"
        )
    return (per_pixel * weights).sum() / weights.sum().clamp_min(1e-12)
