"""Analytic fields with closed-form renderings, for teaching and for testing the renderer."""

from __future__ import annotations

import torch

from nerffeat_lite.fields.base import FieldOutput

__all__ = ["ConstantBox", "SoftSphere"]


class ConstantBox:
    """Constant density ``sigma`` inside an axis-aligned box, zero outside.

    A ray that spends length ``L`` inside has silhouette ``1 - exp(-sigma L)`` and, entering at
    depth ``s0``, expected depth ``s0 + 1/sigma - L exp(-sigma L) / (1 - exp(-sigma L))``.
    Colour is constant; the feature is the 3D position (so a rendered feature is a blended point).

    Args:
        sigma: density inside the box (per unit length).
        box_min: ``(3,)`` lower corner.
        box_max: ``(3,)`` upper corner.
        colour: ``(3,)`` RGB inside the box.
    """

    def __init__(self, sigma: float, box_min, box_max, colour=(0.8, 0.4, 0.1)) -> None:
        if sigma < 0:
            raise ValueError(f"sigma must be >= 0, got {sigma}")
        self.sigma = float(sigma)
        self.box_min = torch.as_tensor(box_min, dtype=torch.float32)
        self.box_max = torch.as_tensor(box_max, dtype=torch.float32)
        self.colour = torch.as_tensor(colour, dtype=torch.float32)

    def __call__(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        box_min = self.box_min.to(points)
        box_max = self.box_max.to(points)
        inside = ((points >= box_min) & (points <= box_max)).all(dim=-1)
        density = inside.to(points.dtype) * self.sigma
        colour = self.colour.to(points).expand(points.shape)
        return FieldOutput(density=density, colour=colour, feature=points)


class SoftSphere:
    """A sphere with a smooth density edge and a position-dependent colour.

    ``sigma(x) = sigma_max * sigmoid((radius - |x - centre|) / softness)``; colour is
    ``0.5 + 0.5 * (x - centre) / radius`` clipped to [0, 1] (a "normal map" look), and the
    feature is ``(x - centre) / radius``.
    """

    def __init__(
        self, radius: float = 0.6, sigma_max: float = 40.0, softness: float = 0.02, centre=(0, 0, 0)
    ) -> None:
        if radius <= 0 or softness <= 0 or sigma_max < 0:
            raise ValueError("radius and softness must be > 0 and sigma_max >= 0")
        self.radius, self.sigma_max, self.softness = float(radius), float(sigma_max), softness
        self.centre = torch.as_tensor(centre, dtype=torch.float32)

    def __call__(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        offset = (points - self.centre.to(points)) / self.radius
        distance = offset.norm(dim=-1) * self.radius
        density = self.sigma_max * torch.sigmoid((self.radius - distance) / self.softness)
        colour = (0.5 + 0.5 * offset).clamp(0.0, 1.0)
        return FieldOutput(density=density, colour=colour, feature=offset)
