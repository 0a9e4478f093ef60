"""Pose-guided re-matching: each pixel re-chooses, among its best feature matches, the point that
the pose agrees with.

PnP-RANSAC fits a pose to each pixel's single best match, and a pixel's best match is often not
its true point but one of several points with nearly the same feature (a neighbour along the
surface, or a symmetric copy). Given RANSAC's pose, `rematch_pose` lets each pixel choose, from
its ``k`` best feature matches (the "pool"), the point that projects nearest to it, keeps the
pixels whose choice lies within a threshold, and solves the pose again on them; the rounds repeat,
an ICP whose correspondences are restricted to what the features allow. No symmetry labels are
needed: on a symmetric object the pool holds the copies and the pose picks the one that agrees
with the rest of the image. An addition to the paper (its pipeline stops at PnP-RANSAC).

Each round's solve is either SQPnP (``object_space=True``,
`nerffeat_lite.inference.pnp.object_space_pose`:
the global minimum of the object-space error, each 3D point's distance to its pixel's line of
sight) or Levenberg-Marquardt on the reprojection error from the current pose
(``cv2.solvePnPRefineLM``). Here the pixels are exact and the 3D points carry the matching noise,
and a fit of the reprojection error then shrinks the object's apparent size, placing it too far
(the attenuation of least squares with noisy regressors, about sigma^2 / s^2 for noise sigma over
a spread s); the object-space error has the noise on its measured side. The choice matters more
than in a single solve: a pose placed too far shrinks every projection, so the pixels choose
candidates that lie farther out on the surface, which keep the next solve too far as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from nerffeat_lite.inference.pnp import object_space_pose, pose_matrix

__all__ = ["RematchResult", "rematch_pose"]


@dataclass
class RematchResult:
    """What `rematch_pose` found.

    Attributes:
        pose: ``(4, 4)`` float64 refined pose (the points' frame to the camera); the given pose
            when no round had enough inliers.
        choice: ``(M,)`` int64, each pixel's chosen pool entry in the last round that refined.
        inliers: ``(I,)`` int64 indices of the pixels within that round's threshold (empty
            when no round refined).
        rounds: how many rounds refined the pose.
    """

    pose: np.ndarray
    choice: np.ndarray
    inliers: np.ndarray
    rounds: int


def _project(points: np.ndarray, pose: np.ndarray, K: np.ndarray) -> np.ndarray:
    """``(..., 3)`` points -> ``(..., 2)`` pixels under ``pose``; points behind the camera get
    infinite pixels, so that they are never chosen."""
    camera = points @ pose[:3, :3].T + pose[:3, 3]
    z = camera[..., 2:3]
    image = camera @ K.T
    with np.errstate(divide="ignore", invalid="ignore"):
        pixels = image[..., :2] / image[..., 2:3]
    return np.where(z > 0, pixels, np.inf)


def rematch_pose(
    pose: np.ndarray,
    pixels: np.ndarray,
    pool: np.ndarray,
    K: np.ndarray,
    thresholds_px: tuple[float, ...] = (8.0, 5.0, 3.0, 3.0),
    min_inliers: int = 6,
    object_space: bool = False,
) -> RematchResult:
    """Refine a pose by letting each pixel re-choose its 3D point among its feature matches.

    Args:
        pose: ``(4, 4)`` initial pose (e.g. PnP-RANSAC's), from the pool's frame to the camera.
        pixels: ``(M, 2)`` observed pixels ``(u, v)``.
        pool: ``(M, k, 3)`` each pixel's candidate 3D points (its ``k`` best feature matches), in
            the pose's units.
        K: ``(3, 3)`` intrinsics.
        thresholds_px: one round per entry: the largest reprojection distance (pixels) of a
            pixel's nearest candidate for the pixel to join that round's refinement.
        min_inliers: a round with fewer inliers, or whose solve fails, stops the rounds (the
            last pose is kept).
        object_space: solve each round with SQPnP on the object-space error instead of
            Levenberg-Marquardt on the reprojection error (see the module docstring).

    Returns:
        `RematchResult`.

    Raises:
        ValueError: for mismatched shapes, a non-finite pose, or a threshold that is not positive.
    """
    pose = np.asarray(pose, dtype=np.float64)
    pixels = np.asarray(pixels, dtype=np.float64)
    pool = np.asarray(pool, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise ValueError(f"pose must be a finite (4, 4) matrix, got shape {pose.shape}")
    if pixels.ndim != 2 or pixels.shape[1] != 2:
        raise ValueError(f"pixels must have shape (M, 2), got {pixels.shape}")
    if pool.ndim != 3 or pool.shape[0] != len(pixels) or pool.shape[2] != 3 or pool.shape[1] < 1:
        raise ValueError(f"pool must have shape (M={len(pixels)}, k >= 1, 3), got {pool.shape}")
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    if not all(math.isfinite(t) and t > 0 for t in thresholds_px):
        raise ValueError(f"thresholds_px must be finite and > 0, got {thresholds_px}")
    choice, inliers, rounds = np.zeros(len(pixels), np.int64), np.zeros(0, np.int64), 0
    rows = np.arange(len(pixels))
    for threshold in thresholds_px:
        distance = np.linalg.norm(_project(pool, pose, K) - pixels[:, None], axis=-1)  # (M, k)
        nearest = distance.argmin(axis=1)
        within = np.flatnonzero(distance[rows, nearest] < threshold)
        if len(within) < min_inliers:
            break
        chosen = np.ascontiguousarray(pool[within, nearest[within]])
        if object_space:
            refined = object_space_pose(chosen, pixels[within], K)
        else:
            rvec, tvec = cv2.solvePnPRefineLM(
                chosen,
                np.ascontiguousarray(pixels[within]),
                K,
                None,
                cv2.Rodrigues(pose[:3, :3])[0],
                pose[:3, 3].reshape(3, 1).copy(),
            )
            refined = pose_matrix(rvec, tvec)
        if refined is None or not np.isfinite(refined).all():
            break
        pose, choice, inliers, rounds = refined, nearest, within, rounds + 1
    return RematchResult(pose, choice, inliers, rounds)
