"""NeRF-Feat's stage-1 field: a positional-encoding MLP for density and a colour MLP.

Architecture (paper, supplementary "Density MLP" / "Color MLP"; public code
``nerffeat/radiance_field.py``), with ``gamma`` the `HarmonicEncoding` (frequencies
``omega0 * 2^k``, ``k = 0..K-1``, sin block then cos block, no raw input; ``K = 60``,
``omega0 = 0.1`` gives 360 features for a 3-vector):

* trunk ``h(x)``: ``Linear(6K, W) - Softplus(10) - Linear(W, W) - Softplus(10)`` (``W = 256``);
* density: ``sigma(x) = s * softplus_10(Linear(W, 1)(h(x)))`` with the head's bias initialised
  to -1.5;
* colour: ``c(x, d) = sigmoid(Linear(W, 3)(softplus_10(Linear(W + 6K, W)([h(x), gamma(d)]))))``,
  the view direction ``d`` encoded by the same harmonics as the position.

Density convention. The public code (PyTorch3D's raymarcher) uses ``raw = softplus_10(.)`` as a
per-*sample* optical thickness: opacity ``alpha_i = 1 - exp(-raw_i)`` whatever the spacing of the
samples. Our renderer integrates a density per unit *length*, ``alpha_i = 1 - exp(-sigma_i
delta_i)``. With ``sigma = s * raw`` the two agree when ``delta_i = 1 / s``; the default
``s = 32`` matches the public coarse pass of 64 samples if its depth range is about 2 long (the
depth of the [-1, 1]^3 cube; the public near/far come from its unpublished data module), and
unlike the public code it stays consistent when the number of samples changes.

Initialisation. With bias -1.5, ``softplus_10(-1.5) ~ 3e-8``: the untrained public field is
empty (a cube crossing has silhouette ~1e-6 to 1e-5) and softplus' slope there is ~3e-7, the start
from which a plain NeRF can collapse to zero density. Pass ``initial_silhouette`` to start
instead from a faint fog: the bias is set so a length-2 ray through the untrained field has about
that silhouette.

Unlike `GridField`, this field is not masked outside the cube (neither is the public one): clip
rays to the cube, as ``sampling.ray_box_intersection`` does.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from nerffeat_lite.fields.base import FieldOutput
from nerffeat_lite.fields.encoding import HarmonicEncoding
from nerffeat_lite.fields.grid import (
    CUBE_CROSSING,
    check_field_inputs,
    cube_lattice,
    density_on_lattice,
    density_shift_for_silhouette,
)

__all__ = ["NerfMLPField"]

PUBLIC_DENSITY_BIAS = -1.5  # density-head bias of the public code


class NerfMLPField(torch.nn.Module):
    """Positional-encoding MLP radiance field; the defaults are the paper's configuration.

    Args:
        n_harmonics: frequencies ``K`` of the position encoding (paper 60; CPU ~6-10).
        omega0: base frequency of the encoding (paper 0.1).
        width: hidden width ``W`` of trunk and colour head (paper 256; CPU ~64).
        trunk_layers: Linear-Softplus layers before the density head (paper 2).
        direction_harmonics: frequencies of the direction encoding (default: ``n_harmonics``,
            as in the paper, which uses the same encoding for both).
        softplus_beta: sharpness of every Softplus (paper 10).
        density_scale: ``s``, density per unit length per unit of head output (see the module
            docstring; 32 reproduces the public per-sample opacities at 64 samples per cube).
        initial_silhouette: None for the public bias -1.5 (empty at init), or a target
            silhouette in (0, 1) of a length-2 ray at init. The bias is set from the head's mean
            output on a lattice over the cube, so the result is close but not exact.

    Example:
        >>> field = NerfMLPField(n_harmonics=4, width=16)
        >>> out = field(torch.zeros(7, 3), torch.tensor([1.0, 0.0, 0.0]).expand(7, 3))
        >>> out.density.shape, out.colour.shape, out.feature
        (torch.Size([7]), torch.Size([7, 3]), None)
    """

    def __init__(
        self,
        n_harmonics: int = 60,
        omega0: float = 0.1,
        width: int = 256,
        trunk_layers: int = 2,
        direction_harmonics: int | None = None,
        softplus_beta: float = 10.0,
        density_scale: float = 32.0,
        initial_silhouette: float | None = None,
    ) -> None:
        super().__init__()
        if width < 1 or trunk_layers < 1:
            raise ValueError(f"width and trunk_layers must be >= 1, got {width}, {trunk_layers}")
        if softplus_beta <= 0 or density_scale <= 0:
            raise ValueError(
                f"softplus_beta and density_scale must be > 0, got {softplus_beta}, {density_scale}"
            )
        direction_harmonics = n_harmonics if direction_harmonics is None else direction_harmonics
        self.n_harmonics, self.omega0, self.width = int(n_harmonics), float(omega0), int(width)
        self.trunk_layers, self.direction_harmonics = int(trunk_layers), int(direction_harmonics)
        self.softplus_beta, self.density_scale = float(softplus_beta), float(density_scale)
        self.initial_silhouette = initial_silhouette
        self.position_encoding = HarmonicEncoding(n_harmonics, omega0)
        self.direction_encoding = HarmonicEncoding(direction_harmonics, omega0)
        layers: list[torch.nn.Module] = []
        inputs = self.position_encoding.output_dim(3)
        for _ in range(trunk_layers):
            layers += [torch.nn.Linear(inputs, width), torch.nn.Softplus(beta=softplus_beta)]
            inputs = width
        self.trunk = torch.nn.Sequential(*layers)
        self.density_head = torch.nn.Linear(width, 1)
        self.colour_head = torch.nn.Sequential(
            torch.nn.Linear(width + self.direction_encoding.output_dim(3), width),
            torch.nn.Softplus(beta=softplus_beta),
            torch.nn.Linear(width, 3),
            torch.nn.Sigmoid(),
        )
        self._initialise_density_bias(initial_silhouette)

    @torch.no_grad()
    def _initialise_density_bias(self, initial_silhouette: float | None) -> None:
        """Set the density-head bias: -1.5, or so the mean head output hits the target."""
        bias = self.density_head.bias
        if initial_silhouette is None:
            bias.fill_(PUBLIC_DENSITY_BIAS)
            return
        target = density_shift_for_silhouette(
            initial_silhouette, CUBE_CROSSING, self.density_scale, self.softplus_beta
        )
        lattice = cube_lattice(9).reshape(-1, 3)
        hidden = self.trunk(self.position_encoding(lattice))
        bias.fill_(target - float((hidden @ self.density_head.weight.T).mean()))

    def config(self) -> dict:
        """Constructor arguments that rebuild this architecture."""
        return {
            "n_harmonics": self.n_harmonics,
            "omega0": self.omega0,
            "width": self.width,
            "trunk_layers": self.trunk_layers,
            "direction_harmonics": self.direction_harmonics,
            "softplus_beta": self.softplus_beta,
            "density_scale": self.density_scale,
            "initial_silhouette": self.initial_silhouette,
        }

    def _density_from_trunk(self, hidden: torch.Tensor) -> torch.Tensor:
        """``s softplus_beta(density_head(h))`` -> ``(...)``."""
        raw = self.density_head(hidden)[..., 0]
        return self.density_scale * F.softplus(raw, beta=self.softplus_beta)

    def density(self, points: torch.Tensor) -> torch.Tensor:
        """Density only (the colour head is skipped).

        Args:
            points: ``(..., 3)`` positions in the normalised frame.

        Returns:
            ``(...)`` density >= 0 per unit length.
        """
        check_field_inputs(points, points, self.density_head.weight)
        return self._density_from_trunk(self.trunk(self.position_encoding(points)))

    def forward(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        """Evaluate the field.

        Args:
            points: ``(..., 3)`` positions in the normalised frame.
            directions: ``(..., 3)`` unit view directions.

        Returns:
            `FieldOutput` with density ``(...)`` >= 0, colour ``(..., 3)`` in [0, 1] and
            ``feature=None`` (the stage-2 feature field is separate).
        """
        check_field_inputs(points, directions, self.density_head.weight)
        hidden = self.trunk(self.position_encoding(points))
        colour_input = torch.cat([hidden, self.direction_encoding(directions)], dim=-1)
        return FieldOutput(
            density=self._density_from_trunk(hidden),
            colour=self.colour_head(colour_input),
            feature=None,
        )

    def density_grid(self, resolution: int = 128, chunk_size: int = 1 << 16) -> torch.Tensor:
        """Densities on `cube_lattice` (for marching cubes), in chunks, without gradients.

        Args:
            resolution: lattice points per axis ``R``.
            chunk_size: points per evaluation.

        Returns:
            ``(R, R, R)`` densities indexed ``[ix, iy, iz]``.
        """
        return density_on_lattice(self.density, resolution, self.density_head.weight, chunk_size)
