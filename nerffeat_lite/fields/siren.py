"""SIREN: a sine-activated MLP from 3D points to feature vectors (stage 2's feature field).

Each hidden layer computes ``sin(omega0 (W x + b))``. With the initialisation of Sitzmann et al.
(2020) — first layer ``W ~ U(-1/n, 1/n)``, later layers ``W ~ U(-sqrt(6/n)/omega0,
sqrt(6/n)/omega0)`` for ``n`` inputs — activations stay well distributed through depth and the
first layer alone acts as a random Fourier encoding of the input with frequencies up to ``omega0``,
so no positional encoding is needed. The output layer is linear, ``W ~ U(-sqrt(6/n), sqrt(6/n))``:
no sine follows it, so it is not divided by ``omega0`` as SIREN's reference code does, and each
output channel starts with a mean square of about 1 (sine activations have one of about 1/2),
near the scale that stage 2 trains the features to (see docs/decisions.md).

As the paper (and SurfEmb), the field takes the point itself (here in the normalised frame,
``[-1, 1]^3``), not its view direction: features are view-independent.
"""

from __future__ import annotations

import math

import torch

__all__ = ["SirenField"]


class SirenField(torch.nn.Module):
    """Map points ``(..., 3)`` to features ``(..., F)``.

    Args:
        feature_dim: output size ``F`` (the paper: 12).
        width: hidden width (the paper's code: 256).
        hidden_layers: number of sine layers (the paper's code: 2).
        omega0: frequency factor of the sine layers (the paper's code and SIREN: 30).

    Example:
        >>> field = SirenField(feature_dim=12, width=32)
        >>> field(torch.zeros(5, 7, 3)).shape
        torch.Size([5, 7, 12])
    """

    def __init__(
        self, feature_dim: int = 12, width: int = 256, hidden_layers: int = 2, omega0: float = 30.0
    ):
        super().__init__()
        if feature_dim < 1 or width < 1 or hidden_layers < 1 or not omega0 > 0:
            raise ValueError(
                "feature_dim, width, hidden_layers must be >= 1 and omega0 > 0, got "
                f"{feature_dim}, {width}, {hidden_layers}, {omega0}"
            )
        self.feature_dim, self.width, self.hidden_layers = feature_dim, width, hidden_layers
        self.omega0 = float(omega0)
        sizes = [3] + [width] * hidden_layers
        self.hidden = torch.nn.ModuleList(
            torch.nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self.output = torch.nn.Linear(width, feature_dim)
        with torch.no_grad():
            for index, layer in enumerate(self.hidden):
                n = layer.in_features
                bound = 1.0 / n if index == 0 else math.sqrt(6.0 / n) / self.omega0
                layer.weight.uniform_(-bound, bound)
            bound = math.sqrt(6.0 / width)
            self.output.weight.uniform_(-bound, bound)

    def config(self) -> dict:
        """Constructor arguments (for checkpoints)."""
        return {
            "feature_dim": self.feature_dim,
            "width": self.width,
            "hidden_layers": self.hidden_layers,
            "omega0": self.omega0,
        }

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if points.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {tuple(points.shape)}")
        x = points
        for layer in self.hidden:
            x = torch.sin(self.omega0 * layer(x))
        return self.output(x)
