"""solve_pnp against poses it must recover: exact, noisy and outlier-ridden synthetic matches.

Ground-truth pixels come from ``cv2.projectPoints`` and errors are computed here, so the checks do
not lean on the module's own projection.
"""

import cv2
import numpy as np
import pytest
import torch

from nerffeat_lite.geometry.cameras import project_points
from nerffeat_lite.inference.pnp import METHODS, PnPConfig, PnPResult, solve_pnp

K = np.array([[300.0, 0.0, 80.0], [0.0, 300.0, 60.0], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 160, 120


def _true_pose(rng: np.random.Generator) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rng.normal(size=3))[0]
    pose[:3, 3] = [rng.uniform(-10, 10), rng.uniform(-10, 10), 500.0]
    return pose


def _matches(rng, n, pose, noise_px=0.0, outlier_ratio=0.0):
    """Points in a 100 mm cube centred 500 mm in front of the camera, their pixels, inlier mask."""
    in_camera = rng.uniform(-50.0, 50.0, (n, 3)) + pose[:3, 3]
    points = (in_camera - pose[:3, 3]) @ pose[:3, :3]  # R^T (c - t): the world points
    rvec = cv2.Rodrigues(pose[:3, :3])[0]
    pixels = cv2.projectPoints(points, rvec, pose[:3, 3], K, None)[0].reshape(n, 2)
    pixels = pixels + rng.normal(0.0, noise_px, (n, 2))
    outlier = rng.permutation(n) < round(outlier_ratio * n)
    pixels[outlier] = rng.uniform([0.0, 0.0], [WIDTH - 1.0, HEIGHT - 1.0], (outlier.sum(), 2))
    return points, pixels, ~outlier


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Rotation error (deg) and translation error relative to the true distance."""
    cosine = (np.trace(estimate[:3, :3].T @ truth[:3, :3]) - 1.0) / 2.0
    rotation = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    translation = np.linalg.norm(estimate[:3, 3] - truth[:3, 3]) / np.linalg.norm(truth[:3, 3])
    return float(rotation), float(translation)


def _rmse(points, pixels, pose) -> float:
    rvec = cv2.Rodrigues(pose[:3, :3])[0]
    projected = cv2.projectPoints(points, rvec, pose[:3, 3], K, None)[0].reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((projected - pixels) ** 2, axis=1))))


@pytest.mark.parametrize("as_torch", [False, True], ids=["numpy", "torch"])
def test_exact_matches_give_the_pose(as_torch):
    rng = np.random.default_rng(0)
    truth = _true_pose(rng)
    points, pixels, _ = _matches(rng, 100, truth)
    if as_torch:
        points, pixels, K_in = torch.from_numpy(points), torch.from_numpy(pixels), torch.tensor(K)
    else:
        K_in = K
    result = solve_pnp(points, pixels, K_in)
    assert isinstance(result, PnPResult)
    assert result.success
    assert isinstance(result.pose, np.ndarray) and result.pose.dtype == np.float64
    assert result.pose.shape == (4, 4)
    np.testing.assert_allclose(result.pose[:3, :3], truth[:3, :3], atol=1e-6)
    assert np.linalg.norm(result.pose[:3, 3] - truth[:3, 3]) < 1e-6 * np.linalg.norm(truth[:3, 3])
    np.testing.assert_array_equal(result.pose[3], [0.0, 0.0, 0.0, 1.0])
    assert sorted(result.inliers.tolist()) == list(range(100))
    assert result.n_matches == 100
    assert result.reprojection_rmse_px < 1e-6
    # The pose follows the package's convention: project_points maps the points onto the pixels.
    projected, depth = project_points(
        torch.tensor(K)[None], torch.from_numpy(result.pose)[None], torch.as_tensor(points)[None]
    )
    np.testing.assert_allclose(projected[0].numpy(), np.asarray(pixels), atol=1e-6)
    assert (depth > 0).all()


@pytest.mark.parametrize(
    ("method", "local_optimisation"),
    [(method, False) for method in METHODS] + [("usac_magsac", True)],
)
def test_pose_survives_60_percent_outliers_and_noise(method, local_optimisation):
    cv2.setRNGSeed(0)  # the classic RANSAC draws from OpenCV's global generator
    rng = np.random.default_rng(1)
    truth = _true_pose(rng)
    points, pixels, inlier = _matches(rng, 300, truth, noise_px=0.5, outlier_ratio=0.6)
    config = PnPConfig(method=method, local_optimisation=local_optimisation)
    result = solve_pnp(points, pixels, K, config)
    assert result.success
    rotation, translation = _errors(result.pose, truth)
    assert rotation < 1.0
    assert translation < 0.01
    found = inlier[result.inliers]
    assert found.mean() > 0.95  # precision
    assert found.sum() > 0.9 * inlier.sum()  # recall
    assert result.reprojection_rmse_px == pytest.approx(
        _rmse(points[result.inliers], pixels[result.inliers], result.pose), rel=1e-9
    )


@pytest.mark.parametrize("n", [0, 1, 3])
def test_fewer_than_four_matches_fail_quietly(n):
    rng = np.random.default_rng(2)
    points, pixels, _ = _matches(rng, n, _true_pose(rng))
    result = solve_pnp(points, pixels, K)
    assert not result.success
    assert np.isnan(result.pose).all()
    assert result.inliers.shape == (0,)
    assert result.n_matches == n
    assert np.isnan(result.reprojection_rmse_px)


def test_too_few_inliers_is_not_a_success():
    rng = np.random.default_rng(3)
    points = rng.uniform(-50.0, 50.0, (60, 3)) + [0.0, 0.0, 500.0]
    pixels = rng.uniform([0.0, 0.0], [WIDTH - 1.0, HEIGHT - 1.0], (60, 2))  # all outliers
    result = solve_pnp(points, pixels, K, PnPConfig(min_inliers=30))
    assert not result.success
    assert len(result.inliers) < 30


@pytest.mark.parametrize(
    ("points_shape", "pixels_shape", "K_shape", "name"),
    [
        ((10, 2), (10, 2), (3, 3), "points_3d"),
        ((10,), (10, 2), (3, 3), "points_3d"),
        ((10, 3), (10, 3), (3, 3), "pixels"),
        ((10, 3), (9, 2), (3, 3), "pixels"),
        ((10, 3), (10, 2), (4, 4), "K"),
        ((10, 3), (10, 2), (1, 3, 3), "K"),
    ],
)
def test_bad_shapes_name_the_argument(points_shape, pixels_shape, K_shape, name):
    K_in = np.broadcast_to(np.eye(*K_shape[-2:]), K_shape)
    with pytest.raises(ValueError, match=name):
        solve_pnp(np.ones(points_shape), np.ones(pixels_shape), K_in)


def test_bad_values_name_the_argument():
    points, pixels = np.ones((10, 3)), np.ones((10, 2))
    points[3, 1] = np.nan
    with pytest.raises(ValueError, match="points_3d"):
        solve_pnp(points, pixels, K)
    with pytest.raises(ValueError, match="K"):
        solve_pnp(np.ones((10, 3)), pixels, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="config"):
        solve_pnp(np.ones((10, 3)), pixels, K, {"method": "epnp"})


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("method", "ransac"),
        ("iterations", 0),
        ("iterations", 10.5),
        ("reprojection_error_px", 0.0),
        ("reprojection_error_px", float("inf")),
        ("confidence", 1.0),
        ("refine", 1),
        ("refine_error", "lm"),
        ("local_optimisation", "yes"),
        ("min_inliers", 3),
        ("seed", -1),
        ("seed", 1.0),
    ],
)
def test_config_checks_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        PnPConfig(**{field: value})


def test_the_seed_decides_usacs_draws():
    # 60 % outliers and 100 iterations: the draws matter. The same seed gives the same pose and
    # inliers whatever ran before (OpenCV's global generator is disturbed in between); the seeds
    # 0-5 do not all give the same inliers.
    rng = np.random.default_rng(6)
    points, pixels, _ = _matches(rng, 300, _true_pose(rng), noise_px=1.0, outlier_ratio=0.6)
    inlier_sets = set()
    for seed in range(6):
        config = PnPConfig(iterations=100, seed=seed)
        first = solve_pnp(points, pixels, K, config)
        cv2.setRNGSeed(1000 + seed)
        again = solve_pnp(points, pixels, K, config)
        assert first.success
        np.testing.assert_array_equal(first.pose, again.pose)
        np.testing.assert_array_equal(first.inliers, again.inliers)
        inlier_sets.add(tuple(first.inliers.tolist()))
    assert len(inlier_sets) > 1
    with pytest.raises(ValueError, match="seed must be 0 for method 'epnp'"):
        PnPConfig(method="epnp", seed=1)


@pytest.mark.parametrize("method", ["usac_magsac", "epnp"])
def test_the_reprojection_polish_is_not_worse_on_noisy_pixels(method):
    """Noise on the pixels: least squares on the reprojection error is the right fit there."""
    rng = np.random.default_rng(4)
    errors = {False: [], True: []}  # refine -> [(rotation deg, translation fraction)] per trial
    for _ in range(5):
        truth = _true_pose(rng)
        points, pixels, _ = _matches(rng, 200, truth, noise_px=1.0, outlier_ratio=0.2)
        results = {}
        for refine in (False, True):
            cv2.setRNGSeed(5)  # same samples, so both runs find the same inliers
            config = PnPConfig(method=method, refine=refine, refine_error="reprojection")
            results[refine] = solve_pnp(points, pixels, K, config)
            assert results[refine].success
            errors[refine].append(_errors(results[refine].pose, truth))
        raw, refined = results[False], results[True]
        np.testing.assert_array_equal(raw.inliers, refined.inliers)
        inliers = refined.inliers
        # Least squares on the inliers cannot raise their reprojection error.
        assert _rmse(points[inliers], pixels[inliers], refined.pose) <= (
            _rmse(points[inliers], pixels[inliers], raw.pose) + 1e-9
        )
        assert errors[True][-1][0] < 1.0 and errors[True][-1][1] < 0.01
    # Nor, on average over the trials, the pose error.
    mean_raw, mean_refined = np.mean(errors[False], axis=0), np.mean(errors[True], axis=0)
    assert (mean_refined <= mean_raw).all(), (mean_raw, mean_refined)


def test_the_object_space_polish_removes_the_depth_bias_of_noisy_points():
    """Noise on the 3D points (as matching gives): the reprojection fit places the object too far
    (attenuation, about sigma^2 / s^2 = 25 / 833 = 3 % of 500 mm), the object-space one does not."""
    rng = np.random.default_rng(7)
    too_far = {"reprojection": [], "object_space": []}  # refine_error -> z error (mm) per trial
    for _ in range(5):
        truth = _true_pose(rng)
        points, pixels, _ = _matches(rng, 300, truth)
        noisy = points + rng.normal(0.0, 5.0, points.shape)
        for refine_error in too_far:
            config = PnPConfig(reprojection_error_px=10.0, refine_error=refine_error)
            result = solve_pnp(noisy, pixels, K, config)
            assert result.success and len(result.inliers) > 290
            too_far[refine_error].append(result.pose[2, 3] - truth[2, 3])
    reprojection, object_space = np.mean(too_far["reprojection"]), np.mean(too_far["object_space"])
    assert reprojection > 6.0, too_far  # measured 12.3 (6-16 per trial)
    assert abs(object_space) < 0.25 * reprojection, too_far  # measured -2.0 (-8 to +2)
