"""Empty-space skipping: evaluate a field only where an occupancy test allows matter."""

from __future__ import annotations

from collections.abc import Callable

import torch

from nerffeat_lite.fields.base import FieldOutput

__all__ = ["OccupancyMaskedField"]


class OccupancyMaskedField(torch.nn.Module):
    """A field that is empty (density 0, colour 0) wherever ``contains`` is false.

    The wrapped field is evaluated only at the points inside, so the cost of a batch follows the
    occupied volume rather than the sampled one. With the visual hull of the training masks as
    ``contains`` (a superset of the object), nothing the masks allow is lost.

    Args:
        field: the field to wrap (any leading shape ``(..., 3)``).
        contains: maps points ``(..., 3)`` to a bool tensor ``(...)``.
    """

    def __init__(self, field: torch.nn.Module, contains: Callable[[torch.Tensor], torch.Tensor]):
        super().__init__()
        self.field = field
        self.contains = contains

    def forward(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        inside = self.contains(points)
        density = points.new_zeros(points.shape[:-1])
        colour = points.new_zeros(points.shape)
        feature = None
        if inside.any():
            out = self.field(points[inside], directions[inside])
            density = density.index_put((inside,), out.density)
            colour = colour.index_put((inside,), out.colour)
            if out.feature is not None:
                feature = points.new_zeros(points.shape[:-1] + out.feature.shape[-1:])
                feature = feature.index_put((inside,), out.feature)
        return FieldOutput(density=density, colour=colour, feature=feature)
