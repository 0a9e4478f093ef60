"""Checks of notebook 04's exercises: the RANSAC threshold sweep, ADD and ADD-S, the 2D error.

Each check recomputes the answer independently (OpenCV's projection and RANSAC, a closed form,
or `nerffeat_lite.evaluation.metrics`) and raises ``AssertionError`` with a hint when it differs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.evaluation.metrics import add, adds, mspd

__all__ = [
    "check_add_adds",
    "check_projection_error",
    "check_threshold_sweep",
    "opencv_inlier_count",
    "synthetic_matches",
    "toy_ring",
]

RANSAC_ITERATIONS = 500
"""The iterations of the sweep's classic RANSAC (the paper's count)."""


def _pose(rotation_vector, translation) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rotation_vector, np.float64).reshape(3, 1))[0]
    pose[:3, 3] = translation
    return pose


def _opencv_pixels(points: np.ndarray, K: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``(N, 2)`` pixels of ``points`` under ``pose`` by ``cv2.projectPoints``."""
    rvec = cv2.Rodrigues(np.ascontiguousarray(pose[:3, :3]))[0]
    pixels, _ = cv2.projectPoints(
        np.ascontiguousarray(points, np.float64), rvec, pose[:3, 3].astype(np.float64), K, None
    )
    return pixels.reshape(-1, 2)


def synthetic_matches(
    seed: int = 0, count: int = 300, outlier_fraction: float = 0.5, noise_px: float = 0.7
) -> dict[str, np.ndarray]:
    """2D-3D matches with a known pose: true matches with pixel noise, and random outliers.

    Returns:
        ``points (N, 3)`` mm, ``pixels (N, 2)``, ``K (3, 3)`` (a 128 px image), ``pose (4, 4)``
        the true object-to-camera pose, ``outlier (N,)`` bool, the matches replaced by random
        pixels.
    """
    rng = np.random.default_rng(seed)
    K = np.array([[500.0, 0.0, 64.0], [0.0, 500.0, 64.0], [0.0, 0.0, 1.0]])
    points = rng.uniform(-40.0, 40.0, (count, 3))
    pose = _pose([0.3, -0.5, 0.2], [5.0, -3.0, 400.0])
    pixels = _opencv_pixels(points, K, pose) + rng.normal(0.0, noise_px, (count, 2))
    outlier = rng.random(count) < outlier_fraction
    pixels[outlier] = rng.uniform(0.0, 128.0, (int(outlier.sum()), 2))
    return {"points": points, "pixels": pixels, "K": K, "pose": pose, "outlier": outlier}


def opencv_inlier_count(points, pixels, K, threshold: float) -> int:
    """Inliers of classic RANSAC (EPnP samples, `RANSAC_ITERATIONS`, OpenCV's RNG seeded 0)."""
    cv2.setRNGSeed(0)
    _, _, _, inliers = cv2.solvePnPRansac(
        np.ascontiguousarray(points, np.float64),
        np.ascontiguousarray(pixels, np.float64),
        np.asarray(K, np.float64),
        None,
        iterationsCount=RANSAC_ITERATIONS,
        reprojectionError=float(threshold),
        flags=cv2.SOLVEPNP_EPNP,
    )
    return 0 if inliers is None else len(inliers)


def check_threshold_sweep(
    reprojection_errors: Callable[..., np.ndarray],
    thresholds: Sequence[float],
    counts: Sequence[int],
    data: dict[str, np.ndarray],
) -> None:
    """Exercise 04.1: reprojection errors, and RANSAC's inlier count for each threshold.

    Args:
        reprojection_errors: ``f(points, pixels, K, pose) -> (N,)`` pixel distances.
        thresholds: the increasing thresholds swept, px.
        counts: the inlier count ``cv2.solvePnPRansac`` returned at each threshold.
        data: `synthetic_matches`'s dict the counts were computed on.
    """
    points, pixels, K, pose = data["points"], data["pixels"], data["K"], data["pose"]
    for name, trial in (
        ("the true pose", pose),
        ("another pose", _pose([0.1, 0.2, -0.3], [1, 2, 380])),
    ):
        expected = np.linalg.norm(_opencv_pixels(points, K, trial) - pixels, axis=1)
        got = np.asarray(reprojection_errors(points, pixels, K, trial), dtype=np.float64)
        if got.shape == expected.shape and np.allclose(got, expected**2, rtol=1e-6):
            raise AssertionError(
                "reprojection_errors: these are squared distances; take the square root"
            )
        assert_close(
            f"reprojection_errors under {name} (hint: project K (R p + t), divide by z, then "
            "the Euclidean distance to the pixel)",
            got,
            expected,
            atol=1e-6,
        )
    thresholds = [float(t) for t in thresholds]
    if len(thresholds) < 2 or any(b <= a for a, b in zip(thresholds, thresholds[1:], strict=False)):
        raise AssertionError(f"thresholds must increase, got {thresholds}")
    counts = [int(c) for c in counts]
    if len(counts) != len(thresholds):
        raise AssertionError(f"{len(counts)} counts for {len(thresholds)} thresholds")
    expected_counts = [opencv_inlier_count(points, pixels, K, t) for t in thresholds]
    if counts != expected_counts:
        raise AssertionError(
            f"inlier counts {counts}, OpenCV gives {expected_counts} (hint: cv2.setRNGSeed(0) "
            f"before each cv2.solvePnPRansac call, iterationsCount={RANSAC_ITERATIONS}, "
            "flags=cv2.SOLVEPNP_EPNP, reprojectionError=threshold)"
        )
    if any(b < a for a, b in zip(counts, counts[1:], strict=False)):
        raise AssertionError(f"the inlier counts should not fall as the threshold grows: {counts}")
    true_inliers = int((~data["outlier"]).sum())
    passed(
        "04.1",
        f"inliers {counts[0]} at {thresholds[0]:g} px rising to {counts[-1]} at "
        f"{thresholds[-1]:g} px; {true_inliers} matches are true",
    )


def toy_ring(radius: float = 50.0, count: int = 36) -> np.ndarray:
    """``(count, 3)`` points evenly on a circle of ``radius`` mm in the plane z = 0: a toy object
    that a turn by ``360 / count`` degrees about z maps onto itself."""
    angles = np.arange(count) * (2.0 * np.pi / count)
    return np.stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(count)], axis=1)


def _turn_z(degrees: float) -> np.ndarray:
    return _pose([0.0, 0.0, np.radians(degrees)], [0.0, 0.0, 0.0])[:3, :3]


def check_add_adds(add_by_hand: Callable[..., float], adds_by_hand: Callable[..., float]) -> None:
    """Exercise 04.2: ADD and ADD-S, each ``f(points, R_est, t_est, R_gt, t_gt) -> mm``.

    Compared with the closed forms on `toy_ring` (a translation offset; a turn by one point
    spacing about the ring's axis) and with `nerffeat_lite.evaluation.metrics` on random poses.
    """
    radius, count = 50.0, 36
    ring = toy_ring(radius, count)
    R_gt, t_gt = _pose([0.4, -0.2, 0.7], [0, 0, 0])[:3, :3], np.array([10.0, -20.0, 600.0])
    offset = np.array([3.0, 4.0, 0.0])
    assert_close(
        "ADD of the ring moved by (3, 4, 0) mm (every point moves by the offset's length)",
        add_by_hand(ring, R_gt, t_gt + offset, R_gt, t_gt),
        np.linalg.norm(offset),
        atol=1e-9,
    )
    step = 360.0 / count
    turned = R_gt @ _turn_z(step)
    assert_close(
        f"ADD of the ring turned by {step:g} degrees about its axis (chord 2 r sin(angle / 2))",
        add_by_hand(ring, turned, t_gt, R_gt, t_gt),
        2.0 * radius * np.sin(np.radians(step) / 2.0),
        atol=1e-9,
    )
    assert_close(
        f"ADD-S of the ring turned by {step:g} degrees (each point lands on its neighbour)",
        adds_by_hand(ring, turned, t_gt, R_gt, t_gt),
        0.0,
        atol=1e-9,
    )
    rng = np.random.default_rng(4)
    points = rng.normal(0.0, 30.0, (200, 3)) * [1.0, 0.6, 0.3]
    for trial in range(3):
        R_est = _pose(rng.normal(0.0, 0.3, 3), [0, 0, 0])[:3, :3] @ R_gt
        t_est = t_gt + rng.normal(0.0, 5.0, 3)
        for name, by_hand, package in (("ADD", add_by_hand, add), ("ADD-S", adds_by_hand, adds)):
            hint = (
                " (hint: the mean over the ground-truth points of the distance to the nearest "
                "estimated point)"
                if name == "ADD-S"
                else " (hint: the mean, not the sum or the maximum, of the point distances)"
            )
            assert_close(
                f"{name} of random pose {trial}{hint}",
                by_hand(points, R_est, t_est, R_gt, t_gt),
                package(R_est, t_est, R_gt, t_gt, points),
                atol=1e-6,
            )
    passed("04.2", "ADD and ADD-S match the closed forms and nerffeat_lite.evaluation.metrics")


def check_projection_error(
    projection_error: Callable[..., tuple[float, float]],
    points: np.ndarray,
    K: np.ndarray,
    pose_est: np.ndarray,
    pose_gt: np.ndarray,
) -> None:
    """Exercise 04.3: ``f(points, K, pose_est, pose_gt) -> (mean, max)`` pixel distance between
    the model points projected by the two poses.

    Checked with ``cv2.projectPoints`` on the given inputs and on a synthetic pair, and the
    maximum against MSPD without symmetries (`nerffeat_lite.evaluation.metrics.mspd`).
    """
    rng = np.random.default_rng(7)
    synthetic = (
        rng.uniform(-40.0, 40.0, (100, 3)),
        np.array([[400.0, 0.0, 80.0], [0.0, 410.0, 60.0], [0.0, 0.0, 1.0]]),
        _pose([0.2, 0.1, -0.1], [2.0, 1.0, 450.0]),
        _pose([0.25, 0.05, -0.1], [0.0, 0.0, 440.0]),
    )
    results = []
    for name, (p, k, est, gt) in (
        ("the test image", (points, K, pose_est, pose_gt)),
        ("a synthetic pair", synthetic),
    ):
        p, k, est, gt = (np.asarray(a, dtype=np.float64) for a in (p, k, est, gt))
        distance = np.linalg.norm(_opencv_pixels(p, k, est) - _opencv_pixels(p, k, gt), axis=1)
        got = projection_error(p, k, est, gt)
        if len(got) != 2:
            raise AssertionError("projection_error must return two numbers: (mean, max)")
        assert_close(
            f"mean 2D projection error on {name} (hint: divide by the depth z after K)",
            got[0],
            distance.mean(),
            atol=1e-6,
        )
        assert_close(f"largest 2D projection error on {name}", got[1], distance.max(), atol=1e-6)
        assert_close(
            f"largest 2D projection error on {name} vs MSPD without symmetries",
            got[1],
            mspd(est[:3, :3], est[:3, 3], gt[:3, :3], gt[:3, 3], p, k, np.eye(4)[None]),
            atol=1e-6,
        )
        results.append(got)
    mean, largest = (float(v) for v in results[0])
    passed("04.3", f"on the test image mean {mean:.2f} px, largest {largest:.2f} px")
