"""Emission-absorption volume rendering: the paper's colour, feature and silhouette equations.

For samples ``i = 1..M`` along a ray with density ``sigma_i`` over intervals of length ``delta_i``
(the paper's ``d_i`` is the optical thickness ``tau_i = sigma_i delta_i``):

* transmittance before sample i: ``T_i = exp(-sum_{j<i} tau_j)``
* opacity of sample i: ``alpha_i = 1 - exp(-tau_i)``
* blend weight: ``w_i = T_i alpha_i``
* colour ``C = sum_i w_i c_i``, feature ``G = sum_i w_i f_i``,
  silhouette ``S = 1 - exp(-sum_i tau_i) = sum_i w_i`` (1 - final transmittance),
  expected depth ``D = sum_i w_i s_i / S``; the depth quantile ``D_q`` is where the normalised
  accumulated weight ``sum_{i<=k} w_i / S`` reaches ``q`` (`quantile_depth`).

(The paper prints ``exp(-sum(-d_j))`` and ``1 - exp(sum d_i)``; the signs there are typos.)
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nerffeat_lite.fields.base import RadianceField
from nerffeat_lite.rendering.sampling import RaySamples

__all__ = ["RenderedRays", "compositing_weights", "quantile_depth", "render_rays"]

_EMPTY = 1e-10  # silhouette below which a ray counts as empty (its depth is reported as 0)


def compositing_weights(
    densities: torch.Tensor, lengths: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Blend weights ``w_i = T_i (1 - exp(-sigma_i delta_i))`` and transmittances ``T_i``.

    Args:
        densities: ``(..., M)`` non-negative densities sigma_i.
        lengths: ``(..., M)`` interval lengths delta_i in the same length unit.

    Returns:
        ``weights (..., M)`` and ``transmittance (..., M + 1)``, where ``transmittance[..., i]`` is
        ``T_i`` (light left before sample i) and ``transmittance[..., -1]`` is the final one.

    Example:
        >>> w, T = compositing_weights(torch.tensor([[1.0, 1.0]]), torch.tensor([[0.5, 0.5]]))
        >>> round(float(w.sum()), 6) == round(1 - float(torch.exp(torch.tensor(-1.0))), 6)
        True
    """
    if densities.shape != lengths.shape:
        raise ValueError(
            f"densities {tuple(densities.shape)} and lengths {tuple(lengths.shape)} differ"
        )
    thickness = densities * lengths
    accumulated = torch.cumsum(thickness, dim=-1)
    zero = torch.zeros_like(accumulated[..., :1])
    transmittance = torch.exp(-torch.cat([zero, accumulated], dim=-1))
    # sum_i w_i telescopes to 1 - T_final, so the silhouette equals the summed weights.
    weights = transmittance[..., :-1] * (1.0 - torch.exp(-thickness))
    return weights, transmittance


@dataclass
class RenderedRays:
    """Per-ray rendering results.

    Attributes:
        colour: ``(N, 3)`` composited colour (plus ``(1 - S) * background`` when one is given).
        feature: ``(N, F)`` composited feature, or None if the field has none.
        silhouette: ``(N,)`` ``1 - T_final`` in [0, 1].
        depth: ``(N,)`` expected depth ``sum w s / S`` in ray-parameter units (camera z for
            z-normalised rays); 0 where the ray is empty.
        weights: ``(N, M)`` blend weights.
        samples: the `RaySamples` the field was evaluated at.
    """

    colour: torch.Tensor
    feature: torch.Tensor | None
    silhouette: torch.Tensor
    depth: torch.Tensor
    weights: torch.Tensor
    samples: RaySamples


def render_rays(
    field: RadianceField,
    origins: torch.Tensor,
    directions: torch.Tensor,
    samples: RaySamples,
    background: torch.Tensor | None = None,
) -> RenderedRays:
    """Evaluate a field along rays and composite colour, feature, silhouette and depth.

    Args:
        field: callable ``(points (N, M, 3), unit directions (N, M, 3)) -> FieldOutput``.
        origins: ``(N, 3)`` ray origins.
        directions: ``(N, 3)`` ray directions; the sample parameters are in units of their
            length, and densities are integrated over world length ``delta * |d|``.
        samples: intervals with tensors of shape ``(N, M)``.
        background: optional ``(3,)`` or ``(N, 3)`` colour behind the object.

    Returns:
        `RenderedRays`.
    """
    if origins.ndim != 2 or origins.shape[-1] != 3 or origins.shape != directions.shape:
        raise ValueError(
            f"origins and directions must be (N, 3), got {tuple(origins.shape)}, "
            f"{tuple(directions.shape)}"
        )
    if samples.points.ndim != 2 or samples.points.shape[0] != origins.shape[0]:
        raise ValueError(
            f"samples must be (N={origins.shape[0]}, M), got {tuple(samples.points.shape)}"
        )
    norms = directions.norm(dim=-1, keepdim=True)  # (N, 1)
    points = origins[:, None, :] + samples.points[..., None] * directions[:, None, :]
    unit_directions = (directions / norms)[:, None, :].expand_as(points)
    output = field(points, unit_directions)
    weights, transmittance = compositing_weights(output.density, samples.lengths * norms)
    silhouette = 1.0 - transmittance[..., -1]
    colour = (weights[..., None] * output.colour).sum(dim=-2)
    if background is not None:
        colour = colour + (1.0 - silhouette)[..., None] * background.to(colour)
    feature = None
    if output.feature is not None:
        feature = (weights[..., None] * output.feature).sum(dim=-2)
    depth = (weights * samples.points).sum(dim=-1) / silhouette.clamp_min(_EMPTY)
    depth = torch.where(silhouette > _EMPTY, depth, torch.zeros_like(depth))
    return RenderedRays(colour, feature, silhouette, depth, weights, samples)


def quantile_depth(
    weights: torch.Tensor, samples: RaySamples, silhouette: torch.Tensor, quantile: float
) -> torch.Tensor:
    """Where along each ray the blend weights, normalised by the silhouette, accumulate
    ``quantile``: inside the interval where the running sum passes it, linearly (the interval's
    weight spread evenly over it).

    For a constant density ``sigma`` from ``t0`` on (and an opaque ray) this is
    ``t0 - ln(1 - q) / sigma``; ``q = 0.5`` is the median termination, which the expected depth
    equals only for a symmetric weight distribution.

    Args:
        weights: ``(N, M)`` blend weights (`compositing_weights`).
        samples: the ``(N, M)`` intervals they belong to.
        silhouette: ``(N,)`` their sums.
        quantile: in (0, 1).

    Returns:
        ``(N,)`` depths in ray-parameter units; 0 where the ray is empty.
    """
    if not 0.0 < quantile < 1.0:
        raise ValueError(f"quantile must lie in (0, 1), got {quantile}")
    if weights.ndim != 2 or weights.shape != samples.starts.shape:
        raise ValueError(
            f"weights {tuple(weights.shape)} must be (N, M) like the samples "
            f"{tuple(samples.starts.shape)}"
        )
    cumulative = torch.cumsum(weights, dim=-1) / silhouette.clamp_min(_EMPTY)[:, None]
    target = cumulative.new_full((weights.shape[0], 1), quantile)
    index = torch.searchsorted(cumulative.contiguous(), target).clamp(max=weights.shape[-1] - 1)
    before = torch.where(
        index > 0, cumulative.gather(-1, (index - 1).clamp_min(0)), torch.zeros_like(target)
    )
    step = cumulative.gather(-1, index) - before
    fraction = ((target - before) / step.clamp_min(_EMPTY)).clamp(0.0, 1.0)
    depth = (samples.starts.gather(-1, index) + fraction * samples.lengths.gather(-1, index))[:, 0]
    return torch.where(silhouette > _EMPTY, depth, torch.zeros_like(depth))
