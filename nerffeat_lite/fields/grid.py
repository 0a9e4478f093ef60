"""A dense voxel-grid radiance field over the cube [-1, 1]^3: the fast field for CPU training.

The grid stores, at ``R^3`` lattice points ``x_i = -1 + 2 i / (R - 1)``, one raw density channel
and ``C`` appearance channels. At a point ``p`` the channels are blended trilinearly from the eight
surrounding lattice points (`nerffeat_lite.fields.trilinear`: ``grid_sample``'s blend with
``align_corners=True``, so the lattice corners sit exactly on the cube's corners), then

* density ``sigma(p) = s * softplus(raw(p) + b)`` inside the cube and 0 outside, per unit length
  of the normalised frame, with scale ``s`` (``density_scale``) and shift ``b`` chosen so that the
  untrained grid (``raw = 0``) gives a ray crossing the cube (length 2) the silhouette
  ``initial_silhouette``: ``2 s softplus(b) = -ln(1 - S0)``. A shifted softplus keeps the gradient
  alive where a plain ``softplus(raw)`` or ``relu`` initialised at 0 would let density collapse;
* colour ``c(p, d) = sigmoid(MLP([a(p), enc(d)]))`` from the appearance channels ``a(p)`` and a
  low-order harmonic encoding of the unit view direction ``d``.

This module also holds the helpers both learned fields share: the lattice used for marching cubes
and density queries, the input checks and the density shift for a target silhouette.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

import torch
import torch.nn.functional as F

from nerffeat_lite.fields.base import FieldOutput
from nerffeat_lite.fields.encoding import HarmonicEncoding
from nerffeat_lite.fields.trilinear import trilinear

__all__ = [
    "GridField",
    "check_field_inputs",
    "cube_lattice",
    "density_on_lattice",
    "density_shift_for_silhouette",
]

CUBE_CROSSING = 2.0  # length of an axis-parallel ray through the centre of [-1, 1]^3


def density_shift_for_silhouette(
    silhouette: float, ray_length: float, density_scale: float, beta: float = 1.0
) -> float:
    """Pre-activation ``b`` with ``s * softplus_beta(b) * L = -ln(1 - S)``.

    A constant density ``sigma = s softplus_beta(b)`` over a ray of length ``L`` has silhouette
    ``S = 1 - exp(-sigma L)``; solving for ``b`` with ``softplus_beta(x) = ln(1 + e^(beta x)) /
    beta`` gives ``b = ln(expm1(beta sigma / s)) / beta``, ``sigma = -ln(1 - S) / L``.

    Args:
        silhouette: target ``S`` in (0, 1).
        ray_length: ``L`` (> 0), in the field's length unit.
        density_scale: ``s`` (> 0), density per unit of softplus output.
        beta: softplus sharpness (> 0).

    Returns:
        ``b`` as a float.

    Example:
        >>> b = density_shift_for_silhouette(0.1, 2.0, 1.0)
        >>> round(1 - math.exp(-2.0 * math.log1p(math.exp(b))), 6)
        0.1
    """
    if not 0.0 < silhouette < 1.0:
        raise ValueError(f"silhouette must be in (0, 1), got {silhouette}")
    if ray_length <= 0 or density_scale <= 0 or beta <= 0:
        raise ValueError("ray_length, density_scale and beta must be > 0")
    sigma = -math.log1p(-silhouette) / ray_length
    return math.log(math.expm1(beta * sigma / density_scale)) / beta


def check_field_inputs(points: torch.Tensor, directions: torch.Tensor, like: torch.Tensor) -> None:
    """Raise ValueError unless ``points`` and ``directions`` are ``(..., 3)`` tensors like ``like``.

    Args:
        points: ``(..., 3)`` sample positions.
        directions: ``(..., 3)`` unit view directions, same shape as ``points``.
        like: a parameter of the field; inputs must share its dtype and device.
    """
    if points.ndim < 1 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {tuple(points.shape)}")
    if directions.shape != points.shape:
        raise ValueError(
            f"directions {tuple(directions.shape)} must match points {tuple(points.shape)}"
        )
    for name, tensor in (("points", points), ("directions", directions)):
        if tensor.dtype != like.dtype or tensor.device != like.device:
            raise ValueError(
                f"{name} are {tensor.dtype} on {tensor.device}; the field is {like.dtype} on "
                f"{like.device} (move one with .to())"
            )


def cube_lattice(
    resolution: int, device: torch.device | None = None, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Regular lattice over [-1, 1]^3 including the faces.

    Args:
        resolution: points per axis ``R`` (>= 2); spacing ``2 / (R - 1)``.
        device: where to create it.
        dtype: floating dtype.

    Returns:
        ``(R, R, R, 3)`` points, ``lattice[i, j, k] = (x_i, x_j, x_k)`` with
        ``x_i = -1 + 2 i / (R - 1)``: the first index runs along x, the last along z.
    """
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    axis = torch.linspace(-1.0, 1.0, resolution, device=device, dtype=dtype)
    return torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), dim=-1)


@torch.no_grad()
def density_on_lattice(
    density: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    like: torch.Tensor,
    chunk_size: int = 1 << 18,
) -> torch.Tensor:
    """Evaluate a density function on `cube_lattice`, in chunks, without gradients.

    Args:
        density: maps ``(P, 3)`` points to ``(P,)`` densities.
        resolution: lattice points per axis ``R``.
        like: tensor whose dtype and device the lattice takes (a parameter of the field).
        chunk_size: points per call (bounds memory).

    Returns:
        ``(R, R, R)`` densities, indexed ``[ix, iy, iz]`` (x first), ready for marching cubes.
    """
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    points = cube_lattice(resolution, like.device, like.dtype).reshape(-1, 3)
    values = torch.cat([density(chunk) for chunk in points.split(chunk_size)])
    return values.reshape(resolution, resolution, resolution)


class GridField(torch.nn.Module):
    """Dense trilinear voxel grid (density + appearance) with a small colour MLP.

    Storage: ``grid`` is a ``(R, R, R, 1 + C)`` parameter indexed ``[z, y, x, channel]``
    (`nerffeat_lite.fields.trilinear`'s layout: the lattice point of a position ``(x, y, z)`` is
    read as ``[iz, iy, ix]``, each point's channels contiguous); channel 0 is raw density,
    channels ``1..C`` are appearance. Both start at 0, so the untrained field is a uniform fog of
    silhouette ``initial_silhouette`` per cube crossing.

    Args:
        resolution: lattice points per axis ``R`` (>= 2); the voxel edge is ``2 / (R - 1)``.
        appearance_channels: ``C`` (>= 1) features per lattice point for the colour head.
        head_width: hidden width of the colour MLP.
        direction_harmonics: frequencies ``1, 2, .., 2^(K-1)`` of the direction encoding, which
            also includes the raw direction (0: raw direction only).
        density_scale: ``s``, density per unit softplus output; larger values reach opaque
            surfaces in fewer optimiser steps (a voxel of edge ``2 / (R - 1)`` is opaque at
            ``sigma ~ R``).
        initial_silhouette: ``S0`` in (0, 1), silhouette of a length-2 ray at initialisation.

    Example:
        >>> field = GridField(resolution=8, appearance_channels=4)
        >>> out = field(torch.zeros(2, 5, 3), torch.tensor([0.0, 0.0, 1.0]).expand(2, 5, 3))
        >>> out.density.shape, out.colour.shape
        (torch.Size([2, 5]), torch.Size([2, 5, 3]))
    """

    def __init__(
        self,
        resolution: int = 96,
        appearance_channels: int = 12,
        head_width: int = 64,
        direction_harmonics: int = 2,
        density_scale: float = 32.0,
        initial_silhouette: float = 0.1,
    ) -> None:
        super().__init__()
        if resolution < 2:
            raise ValueError(f"resolution must be >= 2, got {resolution}")
        if appearance_channels < 1 or head_width < 1:
            raise ValueError(
                f"appearance_channels and head_width must be >= 1, got {appearance_channels}, "
                f"{head_width}"
            )
        self.appearance_channels = int(appearance_channels)
        self.head_width = int(head_width)
        self.direction_harmonics = int(direction_harmonics)
        self.density_scale = float(density_scale)
        self.initial_silhouette = float(initial_silhouette)
        self.density_shift = density_shift_for_silhouette(
            initial_silhouette, CUBE_CROSSING, density_scale
        )
        size = (resolution,) * 3 + (1 + self.appearance_channels,)
        self.grid = torch.nn.Parameter(torch.zeros(size))
        self.direction_encoding = HarmonicEncoding(direction_harmonics, 1.0, include_input=True)
        head_inputs = self.appearance_channels + self.direction_encoding.output_dim(3)
        self.head = torch.nn.Sequential(
            torch.nn.Linear(head_inputs, head_width),
            torch.nn.ReLU(),
            torch.nn.Linear(head_width, 3),
            torch.nn.Sigmoid(),
        )

    @property
    def resolution(self) -> int:
        """Lattice points per axis ``R``."""
        return self.grid.shape[0]

    def config(self) -> dict:
        """Constructor arguments that rebuild this architecture (at the current resolution)."""
        return {
            "resolution": self.resolution,
            "appearance_channels": self.appearance_channels,
            "head_width": self.head_width,
            "direction_harmonics": self.direction_harmonics,
            "density_scale": self.density_scale,
            "initial_silhouette": self.initial_silhouette,
        }

    def _sample(self, grid: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Trilinear blend of ``grid (R, R, R, K)`` at ``points (..., 3)`` -> ``(..., K)``."""
        values = trilinear(grid, points.reshape(-1, 3))
        return values.reshape(*points.shape[:-1], grid.shape[-1])

    def interpolate(self, points: torch.Tensor) -> torch.Tensor:
        """Raw grid channels blended trilinearly at ``points``.

        With lattice index ``u = (p + 1) (R - 1) / 2`` per axis, fractional part ``t`` and corner
        values ``g_{abc}``, the blend is ``sum_{a,b,c in {0,1}} w_a(t_x) w_b(t_y) w_c(t_z)
        g_{abc}`` with ``w_0(t) = 1 - t``, ``w_1(t) = t``; 0 outside the cube.

        Args:
            points: ``(..., 3)`` positions in the normalised frame.

        Returns:
            ``(..., 1 + C)``: raw density first, then the appearance channels.
        """
        if points.ndim < 1 or points.shape[-1] != 3:
            raise ValueError(f"points must have shape (..., 3), got {tuple(points.shape)}")
        return self._sample(self.grid, points)

    def _activate(self, raw: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """``s softplus(raw + b)`` inside the closed cube, 0 outside."""
        inside = (points.abs() <= 1.0).all(dim=-1)
        sigma = self.density_scale * F.softplus(raw + self.density_shift)
        return torch.where(inside, sigma, torch.zeros_like(sigma))

    def density(self, points: torch.Tensor) -> torch.Tensor:
        """Density only (the appearance channels and colour head are skipped).

        Args:
            points: ``(..., 3)`` positions.

        Returns:
            ``(...)`` density >= 0 per unit length, 0 outside [-1, 1]^3.
        """
        check_field_inputs(points, points, self.grid)
        raw = self._sample(self.grid[..., :1], points)[..., 0]
        return self._activate(raw, points)

    def forward(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        """Evaluate the field.

        Args:
            points: ``(..., 3)`` positions in the normalised frame.
            directions: ``(..., 3)`` unit view directions.

        Returns:
            `FieldOutput` with density ``(...)`` >= 0, colour ``(..., 3)`` in [0, 1] and
            ``feature=None``.
        """
        check_field_inputs(points, directions, self.grid)
        values = self._sample(self.grid, points)
        density = self._activate(values[..., 0], points)
        head_input = torch.cat([values[..., 1:], self.direction_encoding(directions)], dim=-1)
        return FieldOutput(density=density, colour=self.head(head_input), feature=None)

    def density_grid(
        self, resolution: int | None = None, chunk_size: int = 1 << 18
    ) -> torch.Tensor:
        """Densities on `cube_lattice` (for marching cubes), without gradients.

        Args:
            resolution: lattice points per axis (default: the grid's own ``R``, where the result
                is exactly ``s softplus(grid + b)`` transposed to x-first order).
            chunk_size: points per evaluation.

        Returns:
            ``(R', R', R')`` densities indexed ``[ix, iy, iz]``.
        """
        resolution = self.resolution if resolution is None else resolution
        return density_on_lattice(self.density, resolution, self.grid, chunk_size)

    @torch.no_grad()
    def upsample(self, new_resolution: int) -> None:
        """Resample the grid to ``new_resolution`` points per axis (coarse-to-fine training).

        Trilinear resizing with ``align_corners=True`` evaluates the current trilinear field at
        the new lattice points, so the field is unchanged there (between them it becomes the
        finer piecewise-trilinear blend). The parameter is replaced: rebuild the optimiser
        (its moment estimates refer to the old tensor).

        Args:
            new_resolution: ``R' >= R``.
        """
        if new_resolution < self.resolution:
            raise ValueError(
                f"new_resolution must be >= the current {self.resolution}, got {new_resolution}"
            )
        resized = F.interpolate(
            self.grid.permute(3, 0, 1, 2)[None],  # (1, K, z, y, x)
            size=(new_resolution,) * 3,
            mode="trilinear",
            align_corners=True,
        )
        self.grid = torch.nn.Parameter(resized[0].permute(1, 2, 3, 0).contiguous())

    def total_variation(
        self, part: Literal["all", "density", "appearance"] = "all"
    ) -> torch.Tensor:
        """Mean squared difference between neighbouring lattice values of the raw grid.

        ``TV = (1/3) sum_{axis} mean_{c, i} (g_c[i + e_axis] - g_c[i])^2`` over the chosen
        channels, in raw (pre-activation) units.

        Args:
            part: ``"all"`` channels, only ``"density"`` (channel 0), or only ``"appearance"``.

        Returns:
            Scalar tensor with gradient.
        """
        channels = {"all": slice(None), "density": slice(0, 1), "appearance": slice(1, None)}
        if part not in channels:
            raise ValueError(f"part must be one of {sorted(channels)}, got {part!r}")
        grid = self.grid[..., channels[part]]
        terms = [grid.diff(dim=axis).square().mean() for axis in (0, 1, 2)]
        return sum(terms) / 3.0

    def grid_parameters(self) -> list[torch.nn.Parameter]:
        """The voxel grid (train with a high learning rate, ~0.05-0.1)."""
        return [self.grid]

    def head_parameters(self) -> list[torch.nn.Parameter]:
        """The colour MLP (train with ~1e-3 to 5e-3)."""
        return list(self.head.parameters())

    def parameter_groups(self, lr_grid: float, lr_head: float) -> list[dict]:
        """Optimiser parameter groups, e.g. ``torch.optim.Adam(field.parameter_groups(0.1, 3e-3))``.

        Args:
            lr_grid: learning rate of the grid.
            lr_head: learning rate of the colour head.

        Returns:
            Two groups: grid first, then head.
        """
        return [
            {"params": self.grid_parameters(), "lr": lr_grid},
            {"params": self.head_parameters(), "lr": lr_head},
        ]
