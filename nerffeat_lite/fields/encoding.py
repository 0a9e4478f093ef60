"""Harmonic (sin/cos) positional encoding of coordinates, as in NeRF and NeRF-Feat.

For an input ``x`` with ``D`` coordinates and frequencies ``f_k = omega0 * 2^k`` (``k = 0..K-1``)
the encoding is the concatenation

    ``[sin(x_d f_k) for d, k]  ++  [cos(x_d f_k) for d, k]  ++  [x] (optional)``

where both blocks are ordered coordinate-major (``d`` outer, ``k`` inner), so the output has
``2 D K`` entries (``+ D`` with the input appended). With NeRF-Feat's ``K = 60``, ``omega0 = 0.1``
and ``D = 3`` that is 360 numbers, the width of the public code's first layer.

Frequencies double each step, so ``K = 60`` reaches ``0.1 * 2^59 ~ 5.8e16``: from ``k ~ 27`` on
(``f ~ 1e7``) the float32 spacing of ``x`` near 1 (~1e-7) already exceeds a period, so those
features are deterministic but alias to noise, and their exact values depend on the sin
implementation (CPU and GPU differ). That is what the public code computes; small CPU configs
use ``K ~ 6-10``.
"""

from __future__ import annotations

import torch

__all__ = ["HarmonicEncoding"]


class HarmonicEncoding(torch.nn.Module):
    """Map ``(..., D)`` coordinates to ``(..., 2 D K [+ D])`` sin/cos features.

    Args:
        n_harmonics: number of frequencies ``K`` (>= 0; 0 with ``include_input`` is the identity).
        omega0: base frequency; frequency ``k`` is ``omega0 * 2^k`` (radians per unit of ``x``).
        include_input: append the raw coordinates after the sin and cos blocks.

    Example:
        >>> encode = HarmonicEncoding(2, omega0=1.0)
        >>> encode(torch.zeros(5, 3)).shape
        torch.Size([5, 12])
    """

    frequencies: torch.Tensor

    def __init__(self, n_harmonics: int, omega0: float = 1.0, include_input: bool = False) -> None:
        super().__init__()
        if n_harmonics < 0 or (n_harmonics == 0 and not include_input):
            raise ValueError(
                f"n_harmonics must be >= 1 (or 0 with include_input), got {n_harmonics}"
            )
        if omega0 <= 0:
            raise ValueError(f"omega0 must be > 0, got {omega0}")
        self.n_harmonics = int(n_harmonics)
        self.omega0 = float(omega0)
        self.include_input = bool(include_input)
        exponents = torch.arange(self.n_harmonics, dtype=torch.float64)
        frequencies = (self.omega0 * 2.0**exponents).to(torch.float32)
        self.register_buffer("frequencies", frequencies, persistent=False)

    def output_dim(self, input_dim: int) -> int:
        """Number of features for ``input_dim`` coordinates: ``2 D K`` (``+ D`` with the input)."""
        return input_dim * (2 * self.n_harmonics + int(self.include_input))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Encode coordinates.

        Args:
            x: ``(..., D)`` coordinates, same dtype and device as the module.

        Returns:
            ``(..., output_dim(D))`` features.
        """
        if x.ndim < 1 or x.shape[-1] < 1:
            raise ValueError(f"x must have shape (..., D) with D >= 1, got {tuple(x.shape)}")
        phases = (x[..., None] * self.frequencies.to(x)).flatten(start_dim=-2)  # (..., D K)
        parts = [phases.sin(), phases.cos()]
        if self.include_input:
            parts.append(x)
        return torch.cat(parts, dim=-1)
