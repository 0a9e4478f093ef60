"""Several cloud points per pixel for PnP: separated candidates, or a symmetry's copies.

On a symmetric object a pixel's best match may sit on another symmetric copy than its
neighbours'; pairing each pixel with several points lets RANSAC pick the copy that agrees with
the rest of the image (the other pairs are outliers to it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from nerffeat_lite.inference.cloud_symmetry import CloudSymmetry

__all__ = ["match_pool", "separated_candidates", "symmetric_copies"]


def separated_candidates(
    features: torch.Tensor,
    cloud_features_t: torch.Tensor,
    cloud_points: np.ndarray,
    k: int,
    separation_mm: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's ``k`` best-matching cloud points, at least ``separation_mm`` apart.

    Greedy over each pixel's best ``4 k`` matches, best first: a match is taken when it is far
    enough from those already taken, so a pixel may get fewer.

    Args:
        features: ``(M, F)`` CNN features of the pixels.
        cloud_features_t: ``(F, N)`` the cloud's features, transposed.
        cloud_points: ``(N, 3)`` the cloud's points (object frame, mm).
        k: candidates per pixel.
        separation_mm: least distance between a pixel's candidates.

    Returns:
        ``(P,)`` int64 pixel index of each pair (the pixel's best match first) and ``(P, 3)``
        the paired points (mm), ``M <= P <= M k``.
    """
    cloud = torch.from_numpy(cloud_points)
    if len(features) == 0 or len(cloud) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    pool = min(4 * k, len(cloud))
    order = (features @ cloud_features_t).topk(pool, dim=1).indices  # (M, pool)
    taken = torch.zeros(order.shape, dtype=torch.bool)
    taken[:, 0] = True
    located = cloud[order]  # (M, pool, 3)
    for j in range(1, pool):
        count = taken.sum(dim=1)
        near = (located[:, :j] - located[:, j : j + 1]).norm(dim=-1) < separation_mm
        taken[:, j] = (count < k) & ~(near & taken[:, :j]).any(dim=1)
    pixel, slot = torch.nonzero(taken, as_tuple=True)  # row-major: each pixel's best first
    return pixel.numpy(), cloud_points[order[pixel, slot].numpy()]


def symmetric_copies(
    points: np.ndarray, symmetry: CloudSymmetry, copies: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's best match and its copies under a found symmetry: all the turns of a
    discrete one, ``copies`` evenly spaced turns of a continuous one.

    Args:
        points: ``(M, 3)`` the pixels' best matches (object frame, mm).
        symmetry: a symmetry of the cloud that was found.
        copies: turns used of a continuous symmetry.

    Returns:
        ``(M S,)`` int64 pixel index of each pair (each pixel's S pairs together, the match
        itself first) and ``(M S, 3)`` the paired points (mm).
    """
    turns = symmetry.turns_deg
    if symmetry.continuous:
        every = np.linspace(0, len(turns), copies, endpoint=False)
        turns = turns[every.astype(np.int64)]
    located = dataclasses.replace(symmetry, turns_deg=turns).copies(points)
    return np.repeat(np.arange(len(points)), len(turns)), located.reshape(-1, 3)


def match_pool(
    features: torch.Tensor,
    cloud_features_t: torch.Tensor,
    cloud_points: np.ndarray,
    k: int,
    symmetry: CloudSymmetry | None = None,
) -> np.ndarray:
    """``(M, k, 3)`` each pixel's ``k`` best-matching cloud points (object frame, mm), best
    first (fewer when the cloud is smaller); with a found ``symmetry``, the copies of each of
    those under its S turns: ``(M, S k, 3)``, each match's copies together.

    Args:
        features: ``(M, F)`` CNN features of the pixels.
        cloud_features_t: ``(F, N)`` the cloud's features, transposed.
        cloud_points: ``(N, 3)`` the cloud's points.
        k: matches per pixel.
        symmetry: a found symmetry of the cloud, or None.
    """
    k = min(k, len(cloud_points))
    if len(features) == 0 or k == 0:
        return np.zeros((len(features), 0, 3))
    best = (features.float() @ cloud_features_t).topk(k, dim=1).indices
    pool = cloud_points[best.numpy()]
    return symmetry.copies(pool).reshape(len(pool), -1, 3) if symmetry is not None else pool
