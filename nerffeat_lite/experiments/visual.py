"""Feature vectors as colours: a PCA projection of ``F``-d features to RGB, shared across images.

Fit the projection once (on a feature cloud), then apply it to every image, so that equal colours
mean equal features across CNN and NeRF feature images.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["PcaProjection", "pca_rgb"]


@dataclass(frozen=True)
class PcaProjection:
    """The first three principal directions of a feature set and the colour range.

    Attributes:
        mean: ``(F,)`` feature mean.
        components: ``(F, 3)`` principal directions (largest variance first).
        low, high: ``(3,)`` 1st and 99th percentiles of the projected fit set, mapped to 0 and 1.
    """

    mean: torch.Tensor
    components: torch.Tensor
    low: torch.Tensor
    high: torch.Tensor


def pca_rgb(
    features: torch.Tensor, projection: PcaProjection | None = None
) -> tuple[torch.Tensor, PcaProjection]:
    """Colour features by their first three principal components.

    Args:
        features: ``(N, F)`` features, ``F >= 3``.
        projection: a projection fitted earlier; None fits one on ``features``.

    Returns:
        ``rgb (N, 3)`` in [0, 1] and the projection used.
    """
    if features.ndim != 2 or features.shape[-1] < 3:
        raise ValueError(
            f"features must have shape (N, F) with F >= 3, got {tuple(features.shape)}"
        )
    features = features.detach().float()
    if projection is None:
        if features.shape[0] < 3:
            raise ValueError("fitting a projection needs at least 3 features")
        mean = features.mean(dim=0)
        _, _, right = torch.linalg.svd(features - mean, full_matrices=False)
        components = right[:3].T
        projected = (features - mean) @ components
        low = torch.quantile(projected, 0.01, dim=0)
        high = torch.quantile(projected, 0.99, dim=0)
        projection = PcaProjection(mean, components, low, high)
    projected = (features - projection.mean) @ projection.components
    span = (projection.high - projection.low).clamp_min(1e-12)
    return ((projected - projection.low) / span).clamp(0.0, 1.0), projection
