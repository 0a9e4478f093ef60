"""Trilinear interpolation of a voxel grid as a weighted sum of 8 rows of a table: fast on a CPU.

``torch.nn.functional.grid_sample`` in 3D runs on one CPU thread, and its backward pass is a
large share of a training step (see docs/decisions.md). The same blend is a bag of eight lattice
rows per point with the trilinear weights: ``embedding_bag(mode="sum", per_sample_weights=w)``
(a threaded gather) forward, ``index_add_`` backward.

The lattice is ``grid_sample``'s (``align_corners=True``, zero padding): lattice point ``i`` of an
axis sits at ``-1 + 2 i / (R - 1)``, and corners outside the lattice contribute 0, so the result
equals ``grid_sample``'s everywhere, inside the cube and out. The values are stored channels last,
``(R, R, R, K)``, so that the table is the lattice itself, with no copy per call. Gradients flow
to the lattice only; `trilinear` falls back to ``grid_sample`` when the points need one too.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["trilinear"]


def _corner_rows(points: torch.Tensor, resolution: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(P, 8)`` row indices into the ``[z, y, x]``-flattened lattice and ``(P, 8)`` weights of
    ``(P, 3)`` points; corners outside the lattice get weight 0 (and a valid row).

    Per axis the two neighbours ``floor(u), floor(u) + 1`` of the lattice index ``u`` have the
    weights ``1 - t, t``; the eight corners are their outer products, ordered x fastest.
    """
    u = (points + 1.0) * ((resolution - 1) / 2.0)  # continuous lattice index per axis
    base = u.floor()
    t = u - base
    index = base.long()[..., None] + torch.arange(2)  # (P, 3, 2): per axis, lower and upper
    weight = torch.stack([1.0 - t, t], dim=-1)
    weight = weight * ((index >= 0) & (index < resolution))  # zero padding
    index = index.clamp(0, resolution - 1)
    x, y, z = index.unbind(dim=1)
    wx, wy, wz = weight.unbind(dim=1)
    rows = (z[:, :, None, None] * resolution + y[:, None, :, None]) * resolution
    rows = rows + x[:, None, None, :]
    weights = wz[:, :, None, None] * wy[:, None, :, None] * wx[:, None, None, :]
    return rows.reshape(-1, 8), weights.reshape(-1, 8)


class _WeightedRows(torch.autograd.Function):
    """``out[p] = sum_k weights[p, k] table[rows[p, k]]``, differentiable in ``table`` only."""

    @staticmethod
    def forward(ctx, table: torch.Tensor, rows: torch.Tensor, weights: torch.Tensor):
        ctx.save_for_backward(rows, weights)
        ctx.table_rows = table.shape[0]
        return F.embedding_bag(rows, table, per_sample_weights=weights, mode="sum")

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        rows, weights = ctx.saved_tensors
        contributions = (grad_out[:, None, :] * weights[..., None]).reshape(-1, grad_out.shape[1])
        grad_table = grad_out.new_zeros(ctx.table_rows, grad_out.shape[1])
        grad_table.index_add_(0, rows.reshape(-1), contributions)
        return grad_table, None, None


def trilinear(lattice: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Trilinear blend of a lattice at points, equal to ``grid_sample(..., align_corners=True)``.

    Args:
        lattice: ``(R, R, R, K)`` values indexed ``[z, y, x, channel]`` (channels last, so that
            each lattice point's ``K`` values are one contiguous row).
        points: ``(P, 3)`` positions ``(x, y, z)``; the lattice spans [-1, 1] on each axis.

    Returns:
        ``(P, K)`` blended values (0 beyond one lattice cell outside the cube).
    """
    if lattice.ndim != 4 or len(set(lattice.shape[:3])) != 1:
        raise ValueError(f"lattice must have shape (R, R, R, K), got {tuple(lattice.shape)}")
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (P, 3), got {tuple(points.shape)}")
    resolution, channels = lattice.shape[0], lattice.shape[3]
    if points.requires_grad:
        volume = lattice.permute(3, 0, 1, 2)[None]  # grid_sample's (1, K, z, y, x)
        values = F.grid_sample(volume, points.reshape(1, 1, 1, -1, 3), align_corners=True)
        return values.reshape(channels, -1).T
    rows, weights = _corner_rows(points, resolution)
    return _WeightedRows.apply(lattice.reshape(-1, channels), rows, weights)
