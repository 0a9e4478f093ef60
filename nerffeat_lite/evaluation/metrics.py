"""Pose-error metrics of the BOP benchmark: ADD, ADD-S, MSSD and MSPD of one estimate.

Evaluation only: these functions read the CAD model points and the symmetries of
``models_info.json`` (:mod:`nerffeat_lite.bop.models`), which fitting and prediction never see.
All poses are model-to-camera, ``x_cam = R x_model + t``, translations and points in mm. Their
recalls and average recalls are in :mod:`nerffeat_lite.evaluation.recall`.

The definitions follow the BOP toolkit (Hodan et al., ECCV 2018 / BOP challenge 2019):

- ADD (Hinterstoisser et al., ACCV 2012): the mean over model points ``p`` of
  ``|(R_e p + t_e) - (R_g p + t_g)|``.
- ADD-S (ADI): the mean, over the model points in the *ground-truth* pose, of the distance to the
  nearest model point in the *estimated* pose (a k-d tree built on the estimated points).
- MSSD: ``min_S max_p |(R_e p + t_e) - (R_g (R_s p + t_s) + t_g)|`` over the symmetry
  transformations ``S = (R_s, t_s)`` of :func:`symmetry_transforms`, in mm.
- MSPD: the same with the points projected by ``K`` (pixels, no lens distortion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from nerffeat_lite.bop.models import ModelInfo

__all__ = [
    "PoseErrors",
    "add",
    "adds",
    "mspd",
    "mssd",
    "pose_errors",
    "symmetry_transforms",
]

#: Largest number of points times symmetries transformed at once by MSSD and MSPD.
_CHUNK_ELEMENTS = 1 << 20


def _rotation(R: ArrayLike, name: str) -> np.ndarray:
    """``R`` as a (3, 3) float64 array, or ValueError naming ``name``."""
    array = np.asarray(R, dtype=np.float64)
    if array.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3), got {array.shape}")
    return array


def _translation(t: ArrayLike, name: str) -> np.ndarray:
    """``t`` of shape (3,) or (3, 1) as a (3,) float64 array, or ValueError naming ``name``."""
    array = np.asarray(t, dtype=np.float64)
    if array.shape not in ((3,), (3, 1)):
        raise ValueError(f"{name} must have shape (3,) or (3, 1), got {array.shape}")
    return array.reshape(3)


def _points(points: ArrayLike) -> np.ndarray:
    """``points`` as a non-empty (N, 3) float64 array, or ValueError."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] == 0:
        raise ValueError(f"points must have shape (N, 3) with N >= 1, got {array.shape}")
    return array


def _symmetries(symmetries: ArrayLike) -> np.ndarray:
    """``symmetries`` as a non-empty (S, 4, 4) float64 array, or ValueError."""
    array = np.asarray(symmetries, dtype=np.float64)
    if array.ndim != 3 or array.shape[1:] != (4, 4) or array.shape[0] == 0:
        raise ValueError(f"symmetries must have shape (S, 4, 4) with S >= 1, got {array.shape}")
    return array


def _pose(R: ArrayLike, t: ArrayLike, suffix: str) -> tuple[np.ndarray, np.ndarray]:
    """Checked ``(R_<suffix>, t_<suffix>)``."""
    return _rotation(R, f"R_{suffix}"), _translation(t, f"t_{suffix}")


def add(
    R_est: ArrayLike, t_est: ArrayLike, R_gt: ArrayLike, t_gt: ArrayLike, points: ArrayLike
) -> float:
    """ADD: mean distance between the model points in the estimated and the true pose.

    Args:
        R_est: (3, 3) estimated model-to-camera rotation.
        t_est: (3,) or (3, 1) estimated translation, mm.
        R_gt: (3, 3) ground-truth rotation.
        t_gt: (3,) or (3, 1) ground-truth translation, mm.
        points: (N, 3) model points, mm.

    Returns:
        The mean over points of ``|(R_est p + t_est) - (R_gt p + t_gt)|``, mm.

    Raises:
        ValueError: If an argument has the wrong shape (the message names it).
    """
    R_est, t_est = _pose(R_est, t_est, "est")
    R_gt, t_gt = _pose(R_gt, t_gt, "gt")
    points = _points(points)
    difference = points @ (R_est - R_gt).T + (t_est - t_gt)
    return float(np.linalg.norm(difference, axis=1).mean())


def adds(
    R_est: ArrayLike, t_est: ArrayLike, R_gt: ArrayLike, t_gt: ArrayLike, points: ArrayLike
) -> float:
    """ADD-S (ADI): mean distance from each true-pose point to the nearest estimated-pose point.

    The direction is BOP's and Hinterstoisser's: the mean runs over the model points in the
    ground-truth pose, the nearest neighbour is searched among those in the estimated pose.

    Args:
        R_est: (3, 3) estimated model-to-camera rotation.
        t_est: (3,) or (3, 1) estimated translation, mm.
        R_gt: (3, 3) ground-truth rotation.
        t_gt: (3,) or (3, 1) ground-truth translation, mm.
        points: (N, 3) model points, mm.

    Returns:
        ``mean_q min_p |(R_gt q + t_gt) - (R_est p + t_est)|``, mm; at most :func:`add`.

    Raises:
        ValueError: If an argument has the wrong shape (the message names it).
    """
    R_est, t_est = _pose(R_est, t_est, "est")
    R_gt, t_gt = _pose(R_gt, t_gt, "gt")
    points = _points(points)
    distances, _ = cKDTree(points @ R_est.T + t_est).query(points @ R_gt.T + t_gt, k=1)
    return float(np.mean(distances))


def _axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations by ``angles`` (n,) rad about the unit vector ``axis`` (Rodrigues)."""
    cross = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    cos, sin = np.cos(angles)[:, None, None], np.sin(angles)[:, None, None]
    return cos * np.eye(3) + sin * cross + (1.0 - cos) * np.outer(axis, axis)


def symmetry_transforms(info: ModelInfo, max_step_rad: float = 0.01) -> np.ndarray:
    """All symmetry transformations of an object, continuous symmetries discretised.

    The discrete set is the identity followed by ``info.symmetries_discrete`` in file order. Each
    continuous symmetry ``(axis, offset)`` becomes the ``n = ceil(2 pi / max_step_rad)`` rotations
    by ``k 2 pi / n`` (``k = 0 .. n - 1``) about the line through ``offset`` along ``axis``:
    ``R_k``, ``t_k = offset - R_k offset``. As in BOP, the rotations of all continuous symmetries
    are pooled into one list and every discrete transform ``D`` is combined with every one of them,
    ``C D`` (``R = R_c R_d``, ``t = R_c t_d + t_c``); without continuous symmetries the result is
    the discrete set.

    BOP's ``max_sym_disc_step`` (0.01 in the BOP19 evaluation) is instead the largest fraction of
    the diameter that the vertex furthest from the axis travels per step; it gives
    ``ceil(pi / 0.01) = 315`` steps of 0.0199 rad, the same set as ``max_step_rad=0.02`` here. The
    default 0.01 rad is twice as fine (629 steps), so its MSSD and MSPD can be slightly lower.

    Args:
        info: The object's models_info entry.
        max_step_rad: Largest angle between consecutive discretised rotations, rad.

    Returns:
        (S, 4, 4) float64 model-to-model transforms, translation in mm, identity first.
        ``S = 1 + n_discrete`` without continuous symmetries, else
        ``(1 + n_discrete) * n_continuous * n``.

    Raises:
        ValueError: If ``max_step_rad`` is not in (0, 2 pi], or ``info`` holds discrete
            symmetries that are not (n, 4, 4).
    """
    step = float(max_step_rad)
    if not (0.0 < step <= 2.0 * math.pi):
        raise ValueError(f"max_step_rad must be in (0, 2 pi], got {max_step_rad!r}")
    discrete = np.asarray(info.symmetries_discrete, dtype=np.float64)
    if discrete.size == 0:
        discrete = discrete.reshape(0, 4, 4)
    if discrete.ndim != 3 or discrete.shape[1:] != (4, 4):
        raise ValueError(
            f"info.symmetries_discrete must have shape (n, 4, 4), got {discrete.shape}"
        )
    discrete = np.concatenate([np.eye(4)[None], discrete])
    if not info.symmetries_continuous:
        return discrete
    n = math.ceil(2.0 * math.pi / step)
    angles = np.arange(n) * (2.0 * math.pi / n)
    continuous = []
    for axis, offset in info.symmetries_continuous:
        axis = np.asarray(axis, dtype=np.float64)
        offset = np.asarray(offset, dtype=np.float64)
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = _axis_rotations(axis / np.linalg.norm(axis), angles)
        T[:, :3, 3] = offset - T[:, :3, :3] @ offset
        continuous.append(T)
    pooled = np.concatenate(continuous)
    # (discrete, continuous) pairs, discrete-major as in BOP: C @ D.
    return np.einsum("cij,djk->dcik", pooled, discrete).reshape(-1, 4, 4)


def _max_distances_per_symmetry(
    R_gt: np.ndarray,
    t_gt: np.ndarray,
    points: np.ndarray,
    symmetries: np.ndarray,
    estimate: np.ndarray,
    K: np.ndarray | None,
) -> np.ndarray:
    """(S,) max over points of the distance between ``estimate`` and each symmetric truth.

    ``estimate`` is (N, 3) camera points (``K`` None) or (N, 2) pixels (``K`` given).
    """
    R_sym = R_gt @ symmetries[:, :3, :3]  # (S, 3, 3)
    t_sym = symmetries[:, :3, 3] @ R_gt.T + t_gt  # (S, 3)
    if K is not None:  # project in one product: K (R p + t) = (K R) p + K t
        R_sym, t_sym = K @ R_sym, t_sym @ K.T
    chunk = max(1, _CHUNK_ELEMENTS // len(points))
    result = np.empty(len(symmetries))
    for start in range(0, len(symmetries), chunk):
        part = slice(start, start + chunk)
        truth = points @ R_sym[part].transpose(0, 2, 1) + t_sym[part, None, :]  # (s, N, 3)
        if K is not None:
            truth = truth[..., :2] / truth[..., 2:]
        truth -= estimate
        result[part] = np.einsum("sni,sni->sn", truth, truth).max(axis=1)
    return np.sqrt(result)


def _project(camera_points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(..., 2) pixels of (..., 3) camera points (no depth check, as in BOP)."""
    homogeneous = camera_points @ K.T
    return homogeneous[..., :2] / homogeneous[..., 2:]


def mssd(
    R_est: ArrayLike,
    t_est: ArrayLike,
    R_gt: ArrayLike,
    t_gt: ArrayLike,
    points: ArrayLike,
    symmetries: ArrayLike,
) -> float:
    """MSSD: maximum symmetry-aware surface distance.

    Args:
        R_est: (3, 3) estimated model-to-camera rotation.
        t_est: (3,) or (3, 1) estimated translation, mm.
        R_gt: (3, 3) ground-truth rotation.
        t_gt: (3,) or (3, 1) ground-truth translation, mm.
        points: (N, 3) model points, mm.
        symmetries: (S, 4, 4) model-to-model symmetry transforms (from
            :func:`symmetry_transforms`; include the identity).

    Returns:
        ``min_S max_p |(R_est p + t_est) - (R_gt (R_s p + t_s) + t_gt)|``, mm.

    Raises:
        ValueError: If an argument has the wrong shape (the message names it).
    """
    R_est, t_est = _pose(R_est, t_est, "est")
    R_gt, t_gt = _pose(R_gt, t_gt, "gt")
    points = _points(points)
    symmetries = _symmetries(symmetries)
    estimate = points @ R_est.T + t_est
    return float(_max_distances_per_symmetry(R_gt, t_gt, points, symmetries, estimate, None).min())


def mspd(
    R_est: ArrayLike,
    t_est: ArrayLike,
    R_gt: ArrayLike,
    t_gt: ArrayLike,
    points: ArrayLike,
    K: ArrayLike,
    symmetries: ArrayLike,
) -> float:
    """MSPD: maximum symmetry-aware projection distance.

    Points are projected as ``(u, v) = (x / z, y / z)`` of ``K x_cam`` with no check that they lie
    in front of the camera (as in BOP).

    Args:
        R_est: (3, 3) estimated model-to-camera rotation.
        t_est: (3,) or (3, 1) estimated translation, mm.
        R_gt: (3, 3) ground-truth rotation.
        t_gt: (3,) or (3, 1) ground-truth translation, mm.
        points: (N, 3) model points, mm.
        K: (3, 3) camera intrinsics, pixels.
        symmetries: (S, 4, 4) model-to-model symmetry transforms (include the identity).

    Returns:
        ``min_S max_p |proj(R_est p + t_est) - proj(R_gt (R_s p + t_s) + t_gt)|``, pixels.

    Raises:
        ValueError: If an argument has the wrong shape (the message names it).
    """
    R_est, t_est = _pose(R_est, t_est, "est")
    R_gt, t_gt = _pose(R_gt, t_gt, "gt")
    points = _points(points)
    K = _rotation(K, "K")
    symmetries = _symmetries(symmetries)
    estimate = _project(points @ R_est.T + t_est, K)
    return float(_max_distances_per_symmetry(R_gt, t_gt, points, symmetries, estimate, K).min())


@dataclass(frozen=True)
class PoseErrors:
    """The four errors of one pose estimate against its ground truth.

    Attributes:
        add: ADD, mm.
        adds: ADD-S, mm.
        mssd: MSSD, mm.
        mspd: MSPD, pixels.
    """

    add: float
    adds: float
    mssd: float
    mspd: float

    @classmethod
    def missing(cls) -> PoseErrors:
        """The errors of an object with no estimate: all ``inf``, never within a threshold."""
        return cls(math.inf, math.inf, math.inf, math.inf)


def pose_errors(
    R_est: ArrayLike,
    t_est: ArrayLike,
    R_gt: ArrayLike,
    t_gt: ArrayLike,
    points: ArrayLike,
    K: ArrayLike,
    info: ModelInfo,
    *,
    symmetries: ArrayLike | None = None,
) -> PoseErrors:
    """ADD, ADD-S, MSSD and MSPD of one estimate.

    Args:
        R_est: (3, 3) estimated model-to-camera rotation.
        t_est: (3,) or (3, 1) estimated translation, mm.
        R_gt: (3, 3) ground-truth rotation.
        t_gt: (3,) or (3, 1) ground-truth translation, mm.
        points: (N, 3) model points, mm.
        K: (3, 3) camera intrinsics, pixels.
        info: The object's models_info entry (for its symmetries).
        symmetries: (S, 4, 4) precomputed ``symmetry_transforms(info)``, to save recomputing them
            for every image; by default computed here with the default step.

    Returns:
        The four errors.

    Raises:
        ValueError: If an argument has the wrong shape (the message names it).
    """
    if symmetries is None:
        symmetries = symmetry_transforms(info)
    return PoseErrors(
        add=add(R_est, t_est, R_gt, t_gt, points),
        adds=adds(R_est, t_est, R_gt, t_gt, points),
        mssd=mssd(R_est, t_est, R_gt, t_gt, points, symmetries),
        mspd=mspd(R_est, t_est, R_gt, t_gt, points, K, symmetries),
    )
