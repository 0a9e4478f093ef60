"""Where to sample along rays: near/far from a bounding box, then stratified intervals.

Samples are *intervals* ``[s_start, s_end]`` that partition ``[near, far]`` exactly, each with one
point ``s`` inside it. Volume rendering integrates density over the interval lengths, so a density
that is constant inside the box is integrated exactly whatever the jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["RaySamples", "ray_box_intersection", "stratified_samples"]


def ray_box_intersection(
    origins: torch.Tensor,
    directions: torch.Tensor,
    box_min: torch.Tensor,
    box_max: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Entry and exit parameters of rays through an axis-aligned box (slab method).

    Points on a ray are ``o + s d``; ``s`` is in units of ``d`` (with z-normalised directions it is
    camera depth). The near value is clamped at 0 so a camera inside the box starts at its centre.

    Args:
        origins: ``(..., 3)`` ray origins.
        directions: ``(..., 3)`` ray directions (any non-zero length).
        box_min: ``(3,)`` lower corner.
        box_max: ``(3,)`` upper corner.

    Returns:
        ``near (...)``, ``far (...)`` and ``hit (...)`` (bool: the ray crosses the box in front
        of its origin). Where ``hit`` is false, near and far are both 0.
    """
    if origins.shape != directions.shape or origins.shape[-1] != 3:
        raise ValueError(
            f"origins and directions must share a shape (..., 3), got {tuple(origins.shape)} "
            f"and {tuple(directions.shape)}"
        )
    box_min = torch.as_tensor(box_min, dtype=origins.dtype, device=origins.device)
    box_max = torch.as_tensor(box_max, dtype=origins.dtype, device=origins.device)
    if not (box_max > box_min).all():
        raise ValueError("box_max must exceed box_min on every axis")
    # Replace exact zeros so 1/d is +-inf and the slab test stays correct.
    tiny = torch.finfo(directions.dtype).tiny
    safe = torch.where(directions.abs() < tiny, torch.full_like(directions, tiny), directions)
    inverse = 1.0 / safe
    s0 = (box_min - origins) * inverse
    s1 = (box_max - origins) * inverse
    near = torch.minimum(s0, s1).amax(dim=-1).clamp_min(0.0)
    far = torch.maximum(s0, s1).amin(dim=-1)
    hit = far > near
    zero = torch.zeros_like(near)
    return torch.where(hit, near, zero), torch.where(hit, far, zero), hit


@dataclass
class RaySamples:
    """Intervals along rays.

    Attributes:
        starts: ``(..., M)`` interval starts.
        ends: ``(..., M)`` interval ends (``starts[..., i + 1] == ends[..., i]``).
        points: ``(..., M)`` the sample parameter inside each interval.
    """

    starts: torch.Tensor
    ends: torch.Tensor
    points: torch.Tensor

    @property
    def lengths(self) -> torch.Tensor:
        """``(..., M)`` interval lengths in units of the ray direction."""
        return self.ends - self.starts


def stratified_samples(
    near: torch.Tensor,
    far: torch.Tensor,
    n_samples: int,
    generator: torch.Generator | None = None,
    jitter: bool = True,
) -> RaySamples:
    """Split ``[near, far]`` into ``n_samples`` equal bins with one sample per bin.

    With ``jitter`` each sample is uniform in its bin (stratified sampling, for training); without,
    it is the bin centre (deterministic, for evaluation).

    Args:
        near: ``(...)`` start of each ray's segment.
        far: ``(...)`` end of each ray's segment (``>= near``).
        n_samples: samples per ray ``M``.
        generator: random generator for the jitter (pass one for reproducible runs).
        jitter: draw the sample uniformly in each bin instead of at its centre.

    Returns:
        `RaySamples` with tensors of shape ``(..., M)``.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if near.shape != far.shape:
        raise ValueError(f"near and far differ in shape: {tuple(near.shape)}, {tuple(far.shape)}")
    fractions = torch.linspace(0.0, 1.0, n_samples + 1, dtype=near.dtype, device=near.device)
    edges = near[..., None] + (far - near)[..., None] * fractions
    starts, ends = edges[..., :-1], edges[..., 1:]
    if jitter:
        u = torch.rand(starts.shape, generator=generator, dtype=near.dtype, device=near.device)
    else:
        u = torch.full_like(starts, 0.5)
    return RaySamples(starts=starts, ends=ends, points=starts + (ends - starts) * u)
