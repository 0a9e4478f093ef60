"""Robust pose from 2D-3D matches: OpenCV's PnP inside RANSAC (USAC/MAGSAC++ or classic).

At inference NeRF-Feat matches each pixel of the query crop to a 3D surface point of the NeRF and
solves for the camera pose with PnP inside RANSAC: most matches of a textureless or occluded object
are wrong, so the solver must find the few hundred good ones among thousands. The pose returned
maps the 3D points' frame (the NeRF frame, or the object frame) into the camera, in the OpenCV
convention of `nerffeat_lite.geometry.cameras`;
`nerffeat_lite.geometry.poses.object_pose_from_anchor` takes a
NeRF-frame pose to the object frame.

OpenCV facts this module relies on (checked in opencv-python-headless 5.1.0.95, where PnP lives in
the ``geometry`` module): ``cv2.solvePnPRansac`` has two overloads. The classic one,
``(obj, img, K, dist, iterationsCount=, reprojectionError=, confidence=, flags=)``, returns
``(ok, rvec, tvec, inliers)`` and raises for fewer than 4 points; it solves minimal samples with
EPnP (P3P for ``SOLVEPNP_P3P``), then refits all inliers with ``flags``' method (EPnP for P3P),
and draws from OpenCV's global RNG (``cv2.setRNGSeed``). The USAC one,
``(obj, img, K, dist, params=cv2.UsacParams())``, returns ``(ok, K, rvec, tvec, inliers)``; its
RNG is seeded by ``UsacParams.randomGeneratorState``, so it is deterministic
(``flags=cv2.USAC_MAGSAC`` in the classic overload gave the same pose and inliers). USAC reports
success with a handful of inliers even on pure noise, hence `PnPConfig.min_inliers`. Inliers come
back as an ``(M, 1)`` int32 array, or ``None``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch

__all__ = [
    "METHODS",
    "REFINE_ERRORS",
    "PnPConfig",
    "PnPResult",
    "object_space_pose",
    "pose_matrix",
    "solve_pnp",
]

METHODS = ("usac_magsac", "epnp", "p3p", "iterative")
"""Accepted `PnPConfig.method` values."""

REFINE_ERRORS = ("object_space", "reprojection")
"""Accepted `PnPConfig.refine_error` values."""

_CLASSIC_FLAGS = {
    "epnp": cv2.SOLVEPNP_EPNP,
    "p3p": cv2.SOLVEPNP_P3P,
    "iterative": cv2.SOLVEPNP_ITERATIVE,
}
_MIN_POINTS = 4  # the fewest matches any of the solvers accept


@dataclass(frozen=True)
class PnPConfig:
    """How `solve_pnp` runs RANSAC.

    The polish minimises the object-space error by default because the matched 3D points, not the
    pixels, carry the noise (see docs/decisions.md for how the defaults were measured).

    Args:
        method: ``"usac_magsac"`` (default; OpenCV USAC with MAGSAC++ scoring) or a classic
            RANSAC with minimal solver ``"epnp"``, ``"p3p"`` or ``"iterative"`` (EPnP samples,
            final Levenberg-Marquardt fit on the inliers).
        iterations: most RANSAC iterations, default 1000 (both kinds stop earlier once
            ``confidence`` is reached).
        reprojection_error_px: inlier threshold on the reprojection distance, in pixels, default
            3 (for MAGSAC++ an upper bound on the noise scale rather than a hard cut).
        confidence: probability of drawing at least one all-inlier sample, in ``(0, 1)``,
            default 0.999.
        refine: polish the pose on the inliers (``refine_error`` says how), default True.
        refine_error: ``"object_space"`` (default): `object_space_pose` on the inliers (SQPnP;
            the polished pose can have a larger reprojection error than RANSAC's);
            ``"reprojection"``: ``cv2.solvePnPRefineLM`` from RANSAC's pose.
        local_optimisation: for ``"usac_magsac"``, run MAGSAC++'s sigma-consensus local
            optimisation (``LOCAL_OPTIM_SIGMA``) on each new best model; default False.
        min_inliers: fewest inliers for a success, at least 4, default 6.
        seed: seed of USAC's draws (``UsacParams.randomGeneratorState``), default 0; other seeds
            give the hypotheses that
            `nerffeat_lite.inference.config.InferenceConfig.hypotheses` compares. The classic
            methods draw from OpenCV's global RNG (``cv2.setRNGSeed``), so they take only 0.

    Raises:
        ValueError: naming the field, for an unknown method or a value out of range.
    """

    method: str = "usac_magsac"
    iterations: int = 1000
    reprojection_error_px: float = 3.0
    confidence: float = 0.999
    refine: bool = True
    refine_error: str = "object_space"
    min_inliers: int = 6
    local_optimisation: bool = False
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.refine_error not in REFINE_ERRORS:
            raise ValueError(
                f"refine_error must be one of {REFINE_ERRORS}, got {self.refine_error!r}"
            )
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int):
            raise ValueError(f"iterations must be an int, got {self.iterations!r}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        threshold = self.reprojection_error_px
        if not (math.isfinite(threshold) and threshold > 0):
            raise ValueError(f"reprojection_error_px must be finite and > 0, got {threshold}")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence}")
        for name in ("refine", "local_optimisation"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be a bool, got {getattr(self, name)!r}")
        if isinstance(self.min_inliers, bool) or not isinstance(self.min_inliers, int):
            raise ValueError(f"min_inliers must be an int, got {self.min_inliers!r}")
        if self.min_inliers < _MIN_POINTS:
            raise ValueError(f"min_inliers must be >= {_MIN_POINTS}, got {self.min_inliers}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {self.seed!r}")
        if self.seed != 0 and self.method != "usac_magsac":
            raise ValueError(
                f"seed must be 0 for method {self.method!r} (OpenCV's global RNG draws its "
                f"samples: cv2.setRNGSeed), got {self.seed}"
            )


@dataclass
class PnPResult:
    """What `solve_pnp` found.

    Attributes:
        success: whether RANSAC returned a pose with at least ``min_inliers`` inliers.
        pose: ``(4, 4)`` float64 transform from the 3D points' frame to the camera, in the units of
            the points; all NaN when no pose was found (a pose with too few inliers is kept, with
            ``success`` False).
        inliers: ``(M,)`` int64 indices of the inlier matches (empty when none).
        n_matches: number of matches given, N.
        reprojection_rmse_px: root-mean-square reprojection distance of the inliers under ``pose``,
            in pixels; NaN when there are no inliers.
    """

    success: bool
    pose: np.ndarray
    inliers: np.ndarray
    n_matches: int
    reprojection_rmse_px: float


def _as_array(value, name: str) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be a numeric array, got {type(value).__name__}") from error
    return array


def _check_inputs(
    points_3d, pixels, K, config
) -> tuple[np.ndarray, np.ndarray, np.ndarray, PnPConfig]:
    points_3d = _as_array(points_3d, "points_3d")
    pixels = _as_array(pixels, "pixels")
    K = _as_array(K, "K")
    if points_3d.ndim != 2 or points_3d.shape[1] != 3:
        raise ValueError(f"points_3d must have shape (N, 3), got {points_3d.shape}")
    if pixels.ndim != 2 or pixels.shape[1] != 2 or pixels.shape[0] != points_3d.shape[0]:
        raise ValueError(
            f"pixels must have shape (N={points_3d.shape[0]}, 2) like points_3d, got {pixels.shape}"
        )
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    for name, array in (("points_3d", points_3d), ("pixels", pixels), ("K", K)):
        if not np.isfinite(array).all():
            raise ValueError(f"{name} contains non-finite values")
    if abs(np.linalg.det(K)) < 1e-12:
        raise ValueError("K is singular")
    if config is None:
        config = PnPConfig()
    elif not isinstance(config, PnPConfig):
        raise ValueError(f"config must be a PnPConfig, got {type(config).__name__}")
    return (
        np.ascontiguousarray(points_3d),
        np.ascontiguousarray(pixels),
        np.ascontiguousarray(K),
        config,
    )


def _ransac(points_3d, pixels, K, config):
    """Run OpenCV's RANSAC; return ``(ok, rvec, tvec, inliers (M,) int64)``."""
    if config.method == "usac_magsac":
        params = cv2.UsacParams()
        params.threshold = float(config.reprojection_error_px)
        params.maxIterations = int(config.iterations)
        params.confidence = float(config.confidence)
        params.sampler = cv2.SAMPLING_UNIFORM
        params.randomGeneratorState = int(config.seed)
        params.score = cv2.SCORE_METHOD_MAGSAC
        params.loMethod = (
            cv2.LOCAL_OPTIM_SIGMA if config.local_optimisation else cv2.LOCAL_OPTIM_NULL
        )
        ok, _, rvec, tvec, inliers = cv2.solvePnPRansac(points_3d, pixels, K, None, params=params)
    else:
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(
            points_3d,
            pixels,
            K,
            None,
            iterationsCount=int(config.iterations),
            reprojectionError=float(config.reprojection_error_px),
            confidence=float(config.confidence),
            flags=_CLASSIC_FLAGS[config.method],
        )
    inliers = np.zeros(0, np.int64) if inliers is None else inliers.reshape(-1).astype(np.int64)
    return bool(ok), rvec, tvec, inliers


def pose_matrix(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """OpenCV's ``(3, 1)`` Rodrigues vector and translation -> ``(4, 4)`` float64 pose."""
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))[0]
    pose[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return pose


def object_space_pose(
    points_3d: np.ndarray, pixels: np.ndarray, K: np.ndarray
) -> np.ndarray | None:
    """The pose minimising the object-space error of matches, by SQPnP (``cv2.SOLVEPNP_SQPNP``).

    The object-space error of a match is the distance of its 3D point, moved into the camera, to
    its pixel's line of sight; SQPnP finds its global minimum over rotations and translations, so
    no initial pose is needed.

    Args:
        points_3d: ``(N, 3)`` float64 points, N >= 3.
        pixels: ``(N, 2)`` float64 pixels ``(u, v)``.
        K: ``(3, 3)`` intrinsics.

    Returns:
        ``(4, 4)`` float64 pose from the points' frame to the camera, or None where OpenCV fails
        or returns a non-finite pose.
    """
    try:
        ok, rvec, tvec = cv2.solvePnP(
            np.ascontiguousarray(points_3d, dtype=np.float64),
            np.ascontiguousarray(pixels, dtype=np.float64),
            np.ascontiguousarray(K, dtype=np.float64),
            None,
            flags=cv2.SOLVEPNP_SQPNP,
        )
    except cv2.error:
        return None
    if not ok:
        return None
    pose = pose_matrix(rvec, tvec)
    return pose if np.isfinite(pose).all() else None


def _rmse_px(points_3d: np.ndarray, pixels: np.ndarray, K: np.ndarray, pose: np.ndarray) -> float:
    if len(points_3d) == 0:
        return float("nan")
    image = (points_3d @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    residual = image[:, :2] / image[:, 2:3] - pixels
    return float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))


def solve_pnp(points_3d, pixels, K, config: PnPConfig | None = None) -> PnPResult:
    """Estimate a camera pose from 2D-3D matches with outliers.

    Args:
        points_3d: ``(N, 3)`` matched 3D points (any unit; the pose's translation comes out in it),
            numpy array or torch tensor.
        pixels: ``(N, 2)`` their observed pixels ``(u, v)``, integer at pixel centres.
        K: ``(3, 3)`` intrinsics (no distortion).
        config: RANSAC settings; `PnPConfig` defaults if None.

    Returns:
        A `PnPResult` (numpy arrays). Fewer than 4 matches, or an OpenCV failure on degenerate
        matches, give ``success=False`` rather than an exception.

    Raises:
        ValueError: naming the argument, for a wrong shape, non-finite values or a singular ``K``.

    Example:
        >>> K = np.array([[300.0, 0, 80], [0, 300.0, 60], [0, 0, 1]])
        >>> points = np.random.default_rng(0).uniform(-50, 50, (20, 3)) + [0, 0, 500]
        >>> image = points @ K.T
        >>> result = solve_pnp(points, image[:, :2] / image[:, 2:], K)
        >>> result.success, bool(np.allclose(result.pose, np.eye(4), atol=1e-6))
        (True, True)
    """
    points_3d, pixels, K, config = _check_inputs(points_3d, pixels, K, config)
    n_matches = len(points_3d)
    failed = PnPResult(False, np.full((4, 4), np.nan), np.zeros(0, np.int64), n_matches, np.nan)
    if n_matches < _MIN_POINTS:
        return failed
    try:
        ok, rvec, tvec, inliers = _ransac(points_3d, pixels, K, config)
    except cv2.error:
        return failed
    if not ok or rvec is None or tvec is None:
        return failed
    enough = len(inliers) >= config.min_inliers
    if config.refine and enough and config.refine_error == "reprojection":
        rvec, tvec = cv2.solvePnPRefineLM(
            points_3d[inliers], pixels[inliers], K, None, rvec.copy(), tvec.copy()
        )
    pose = pose_matrix(rvec, tvec)
    if config.refine and enough and config.refine_error == "object_space":
        polished = object_space_pose(points_3d[inliers], pixels[inliers], K)
        pose = pose if polished is None else polished
    if not np.isfinite(pose).all():
        return failed
    rmse = _rmse_px(points_3d[inliers], pixels[inliers], K, pose)
    return PnPResult(enough, pose, inliers, n_matches, rmse)
