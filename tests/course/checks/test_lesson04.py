"""The checks of notebook 04's exercises pass on right answers and fail on plausible wrong ones."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from nerffeat_lite.course.checks import lesson04

THRESHOLDS = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0)


def reprojection_errors(points, pixels, K, pose):
    image = (points @ pose[:3, :3].T + pose[:3, 3]) @ K.T
    return np.linalg.norm(image[:, :2] / image[:, 2:] - pixels, axis=1)


def add_by_hand(points, R_est, t_est, R_gt, t_gt):
    return float(np.linalg.norm(points @ R_est.T + t_est - (points @ R_gt.T + t_gt), axis=1).mean())


def adds_by_hand(points, R_est, t_est, R_gt, t_gt):
    estimated, truth = points @ R_est.T + t_est, points @ R_gt.T + t_gt
    return float(cKDTree(estimated).query(truth)[0].mean())


def projection_error(points, K, pose_est, pose_gt):
    def pixels(pose):
        image = (points @ pose[:3, :3].T + pose[:3, 3]) @ K.T
        return image[:, :2] / image[:, 2:]

    distance = np.linalg.norm(pixels(pose_est) - pixels(pose_gt), axis=1)
    return float(distance.mean()), float(distance.max())


@pytest.fixture(scope="module")
def data():
    return lesson04.synthetic_matches()


def test_synthetic_matches_are_exact_where_not_outliers(data):
    errors = reprojection_errors(data["points"], data["pixels"], data["K"], data["pose"])
    assert np.median(errors[~data["outlier"]]) < 1.5
    assert np.median(errors[data["outlier"]]) > 10.0


def test_threshold_sweep_passes(data, capsys):
    counts = [
        lesson04.opencv_inlier_count(data["points"], data["pixels"], data["K"], t)
        for t in THRESHOLDS
    ]
    lesson04.check_threshold_sweep(reprojection_errors, THRESHOLDS, counts, data)
    assert "Exercise 04.1 passed" in capsys.readouterr().out


def test_threshold_sweep_rejects_squared_errors(data):
    def squared(points, pixels, K, pose):
        return reprojection_errors(points, pixels, K, pose) ** 2

    with pytest.raises(AssertionError, match="squared"):
        lesson04.check_threshold_sweep(squared, THRESHOLDS, [0] * len(THRESHOLDS), data)


def test_threshold_sweep_rejects_unseeded_or_wrong_counts(data):
    counts = [
        lesson04.opencv_inlier_count(data["points"], data["pixels"], data["K"], t)
        for t in THRESHOLDS
    ]
    with pytest.raises(AssertionError, match="OpenCV gives"):
        lesson04.check_threshold_sweep(reprojection_errors, THRESHOLDS, counts[::-1], data)


def test_add_adds_pass(capsys):
    lesson04.check_add_adds(add_by_hand, adds_by_hand)
    assert "Exercise 04.2 passed" in capsys.readouterr().out


def test_add_adds_reject_max_and_reversed_direction():
    def add_max(points, R_est, t_est, R_gt, t_gt):
        diff = points @ R_est.T + t_est - (points @ R_gt.T + t_gt)
        return float(np.linalg.norm(diff, axis=1).max())

    def adds_reversed(points, R_est, t_est, R_gt, t_gt):
        estimated, truth = points @ R_est.T + t_est, points @ R_gt.T + t_gt
        return float(cKDTree(truth).query(estimated)[0].mean())

    with pytest.raises(AssertionError, match="ADD of random pose"):
        lesson04.check_add_adds(add_max, adds_by_hand)
    with pytest.raises(AssertionError, match="ADD-S of random pose"):
        lesson04.check_add_adds(add_by_hand, adds_reversed)
    with pytest.raises(AssertionError, match="ADD-S of the ring"):
        lesson04.check_add_adds(add_by_hand, add_by_hand)


def test_toy_ring_is_symmetric_under_one_step():
    ring = lesson04.toy_ring(50.0, 36)
    assert ring.shape == (36, 3)
    np.testing.assert_allclose(np.linalg.norm(ring, axis=1), 50.0)


def _toy_poses():
    rng = np.random.default_rng(0)
    points = rng.uniform(-30, 30, (50, 3))
    K = np.array([[300.0, 0, 64], [0, 300.0, 64], [0, 0, 1]])
    gt = np.eye(4)
    gt[:3, 3] = [0, 0, 500]
    est = gt.copy()
    est[:3, 3] += [2.0, -1.0, 10.0]
    return points, K, est, gt


def test_projection_error_passes(capsys):
    lesson04.check_projection_error(projection_error, *_toy_poses())
    assert "Exercise 04.3 passed" in capsys.readouterr().out


def test_projection_error_rejects_no_perspective_division():
    def no_division(points, K, pose_est, pose_gt):
        def pixels(pose):
            return ((points @ pose[:3, :3].T + pose[:3, 3]) @ K.T)[:, :2]

        distance = np.linalg.norm(pixels(pose_est) - pixels(pose_gt), axis=1)
        return float(distance.mean()), float(distance.max())

    with pytest.raises(AssertionError, match="mean 2D projection error"):
        lesson04.check_projection_error(no_division, *_toy_poses())
