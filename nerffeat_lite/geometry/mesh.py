"""Meshes from density grids (marching cubes) and point-set distances to compare them.

A density grid samples a field on a regular lattice over ``[-1, 1]^3`` (the normalised frame of
:mod:`nerffeat_lite.geometry.bounds`) *including its faces*, index order ``(x, y, z)``: ``grid[i, j,
k]``
is the density at ``(x_i, x_j, x_k)`` with ``x_i = -1 + 2 i / (R - 1)``, i.e.
``torch.linspace(-1, 1, R)`` per axis and ``meshgrid(..., indexing="ij")``. Marching cubes finds
the surface where the density crosses ``level`` (higher inside); faces are wound so normals point
outwards.

Example:
    >>> axis = np.linspace(-1.0, 1.0, 32)
    >>> points = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    >>> sphere = extract_mesh(0.5 - np.linalg.norm(points, axis=-1), level=0.0)
    >>> bool(sphere.is_watertight)
    True
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes

from nerffeat_lite.geometry.bounds import Bounds

__all__ = ["chamfer_distance", "extract_mesh", "sample_surface"]


def extract_mesh(
    density_grid: np.ndarray | torch.Tensor,
    level: float,
    bounds: Bounds | None = None,
    largest_component: bool = False,
) -> trimesh.Trimesh:
    """The ``level`` iso-surface of a density grid over ``[-1, 1]^3`` as a triangle mesh.

    Args:
        density_grid: ``(Rx, Ry, Rz)`` densities (usually cubic, each side >= 2) on the lattice
            ``x_i = -1 + 2 i / (R - 1)`` over ``[-1, 1]^3``, index order ``(x, y, z)`` (see the
            module docstring).
        level: iso-value, strictly between the grid's minimum and maximum.
        bounds: when given, vertices are mapped from the normalised frame to the world frame
            (``bounds.from_normalised``, e.g. mm); otherwise they stay normalised.
        largest_component: keep only the connected component with the most faces (drops
            floaters).

    Returns:
        The mesh (vertices ``(V, 3)`` float64 with float32 precision, faces ``(F, 3)``), normals
        outwards, no degenerate faces. It is open where the surface reaches the cube's faces.

    Raises:
        ValueError: for a grid that is not 3-D with sides >= 2, non-finite values, or a
            ``level`` outside the open range of the grid's values.
    """
    if isinstance(density_grid, torch.Tensor):
        density_grid = density_grid.detach().cpu().numpy()
    grid = np.asarray(density_grid, dtype=np.float64)
    if grid.ndim != 3 or min(grid.shape) < 2:
        raise ValueError(f"density_grid must have shape (Rx, Ry, Rz), sides >= 2, got {grid.shape}")
    if not np.isfinite(grid).all():
        raise ValueError("density_grid contains non-finite values")
    low, high = grid.min(), grid.max()
    if not low < level < high:
        raise ValueError(f"level {level} must lie strictly between the grid's {low} and {high}")
    spacing = 2.0 / (np.array(grid.shape, dtype=np.float64) - 1.0)
    vertices, faces, _, _ = marching_cubes(
        grid, level=level, spacing=tuple(spacing), allow_degenerate=False
    )
    vertices = vertices.astype(np.float64) - 1.0  # index * spacing, from the corner (-1, -1, -1)
    if bounds is not None:
        vertices = bounds.from_normalised(vertices)
    # skimage winds faces clockwise seen from outside for values higher inside: flip them.
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces[:, ::-1], process=False)
    if largest_component:
        components = mesh.split(only_watertight=False)
        mesh = max(components, key=lambda part: len(part.faces))
    return mesh


def _points(points: np.ndarray, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"{name} must have shape (N, 3) with N >= 1, got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError(f"{name} contains non-finite values")
    return points


def chamfer_distance(
    a_points: np.ndarray, b_points: np.ndarray, threshold: float | None = None
) -> dict[str, float]:
    """Nearest-neighbour distances between two point sets, both ways, and the F-score.

    ``a_to_b = mean_{a in A} min_{b in B} ||a - b||`` (and ``b_to_a`` likewise);
    ``mean = (a_to_b + b_to_a) / 2``. Precision is the fraction of ``A`` within ``threshold`` of
    ``B``, recall the fraction of ``B`` within ``threshold`` of ``A``, and
    ``f_score = 2 P R / (P + R)`` (0 when both are 0). Take ``A`` as the reconstruction and
    ``B`` as the reference.

    Args:
        a_points: ``(N, 3)`` points, any unit (mm in the world frame).
        b_points: ``(M, 3)`` points, same unit.
        threshold: match distance in that unit (> 0); None takes 1 % of the diagonal of
            ``B``'s axis-aligned box.

    Returns:
        Python floats under ``mean``, ``a_to_b``, ``b_to_a``, ``precision``, ``recall``,
        ``f_score`` and ``threshold`` (the one used).

    Example:
        >>> chamfer_distance([[0, 0, 0], [10, 0, 0]], [[0, 0, 0]], threshold=1.0)["a_to_b"]
        5.0
    """
    a_points, b_points = _points(a_points, "a_points"), _points(b_points, "b_points")
    if threshold is None:
        threshold = 0.01 * float(np.linalg.norm(b_points.max(axis=0) - b_points.min(axis=0)))
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be positive, got {threshold} (points all equal?)")
    a_to_b, _ = cKDTree(b_points).query(a_points)
    b_to_a, _ = cKDTree(a_points).query(b_points)
    precision = float(np.mean(a_to_b <= threshold))
    recall = float(np.mean(b_to_a <= threshold))
    total = precision + recall
    return {
        "mean": float((a_to_b.mean() + b_to_a.mean()) / 2.0),
        "a_to_b": float(a_to_b.mean()),
        "b_to_a": float(b_to_a.mean()),
        "precision": precision,
        "recall": recall,
        "f_score": 2.0 * precision * recall / total if total > 0 else 0.0,
        "threshold": float(threshold),
    }


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    """Points drawn uniformly by area on a mesh's surface.

    Args:
        mesh: a triangle mesh with positive area.
        n: number of points (>= 1).
        seed: random seed; the same seed gives the same points.

    Returns:
        ``(n, 3)`` float64 points, in the mesh's unit.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be a positive int, got {n!r}")
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise ValueError("mesh has no surface to sample (no faces or zero area)")
    points, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(points, dtype=np.float64)
