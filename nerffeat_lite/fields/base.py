"""The interface every field implements: points and directions in; density, colour, feature out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch

__all__ = ["FieldOutput", "RadianceField"]


@dataclass
class FieldOutput:
    """What a field returns at ``(..., S)`` sample points.

    Attributes:
        density: ``(..., S)`` volume density sigma >= 0, per unit length of the field's frame.
        colour: ``(..., S, 3)`` RGB in [0, 1] (may depend on the view direction).
        feature: ``(..., S, F)`` view-independent feature, or None for fields without one.
    """

    density: torch.Tensor
    colour: torch.Tensor
    feature: torch.Tensor | None = None


class RadianceField(Protocol):
    """A callable field: ``field(points, directions) -> FieldOutput``.

    Args:
        points: ``(..., S, 3)`` sample positions in the field's frame.
        directions: ``(..., S, 3)`` unit viewing directions of the rays through them.
    """

    def __call__(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput: ...
