"""Render whole images from a field: rays for every pixel, clipped to a box, in chunks."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nerffeat_lite.fields.base import RadianceField
from nerffeat_lite.geometry.cameras import camera_rays, pixel_grid
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import quantile_depth, render_rays

__all__ = ["RenderedImage", "render_image"]


@dataclass
class RenderedImage:
    """Images rendered from one camera.

    Attributes:
        colour: ``(H, W, 3)`` RGB.
        silhouette: ``(H, W)`` in [0, 1].
        depth: ``(H, W)`` camera depth (0 where empty), in the field's length unit: the expected
            depth, or a depth quantile (`render_image`'s ``depth_quantile``).
        feature: ``(H, W, F)`` or None.
    """

    colour: torch.Tensor
    silhouette: torch.Tensor
    depth: torch.Tensor
    feature: torch.Tensor | None


@torch.no_grad()
def render_image(
    field: RadianceField,
    K: torch.Tensor,
    world_to_camera: torch.Tensor,
    height: int,
    width: int,
    box_min,
    box_max,
    n_samples: int = 64,
    background: torch.Tensor | None = None,
    samples_per_chunk: int = 1 << 18,
    depth_quantile: float | None = None,
) -> RenderedImage:
    """Render colour, silhouette, depth and feature images without gradients.

    Rays that miss the box are empty. Samples sit at bin centres (no jitter), so the result is
    deterministic.

    Args:
        field: the field to render.
        K: ``(3, 3)`` intrinsics.
        world_to_camera: ``(4, 4)`` pose of the field's frame in the camera.
        height: image height H.
        width: image width W.
        box_min: ``(3,)`` lower corner of the field's bounding box.
        box_max: ``(3,)`` upper corner.
        n_samples: samples per ray.
        background: optional ``(3,)`` colour behind the field.
        samples_per_chunk: field evaluations at once; bounds memory (rays per chunk =
            ``samples_per_chunk // n_samples``).
        depth_quantile: None for the expected depth, or the depth where the weights accumulate
            this fraction of the silhouette (`nerffeat_lite.rendering.volume.quantile_depth`).

    Returns:
        `RenderedImage`.
    """
    if depth_quantile is not None and not 0.0 < depth_quantile < 1.0:
        raise ValueError(f"depth_quantile must lie in (0, 1), got {depth_quantile}")
    pixels = pixel_grid(height, width, device=K.device, dtype=K.dtype)
    origins, directions = camera_rays(K[None], world_to_camera[None], pixels[None])
    origins, directions = origins[0], directions[0]
    count = origins.shape[0]
    colour = torch.zeros(count, 3, dtype=K.dtype, device=K.device)
    if background is not None:
        colour[:] = background.to(colour)
    silhouette = torch.zeros(count, dtype=K.dtype, device=K.device)
    depth = torch.zeros_like(silhouette)
    feature = None
    near, far, hit = ray_box_intersection(origins, directions, box_min, box_max)
    hit_index = torch.nonzero(hit).squeeze(-1)
    chunk = max(1, samples_per_chunk // n_samples)
    for start in range(0, hit_index.numel(), chunk):
        index = hit_index[start : start + chunk]
        samples = stratified_samples(near[index], far[index], n_samples, jitter=False)
        out = render_rays(field, origins[index], directions[index], samples, background)
        colour[index] = out.colour
        silhouette[index] = out.silhouette
        depth[index] = (
            out.depth
            if depth_quantile is None
            else quantile_depth(out.weights, out.samples, out.silhouette, depth_quantile)
        )
        if out.feature is not None:
            if feature is None:
                feature = torch.zeros(count, out.feature.shape[-1], dtype=K.dtype, device=K.device)
            feature[index] = out.feature
    return RenderedImage(
        colour=colour.reshape(height, width, 3),
        silhouette=silhouette.reshape(height, width),
        depth=depth.reshape(height, width),
        feature=None if feature is None else feature.reshape(height, width, -1),
    )
