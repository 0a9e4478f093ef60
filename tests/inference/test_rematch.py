import cv2
import numpy as np
import pytest

from nerffeat_lite.inference.rematch import rematch_pose

K = np.array([[300.0, 0, 32], [0, 300.0, 32], [0, 0, 1]])


def _pose(rvec, t) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float))[0]
    pose[:3, 3] = t
    return pose


def _pixels(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    image = (points @ pose[:3, :3].T + pose[:3, 3]) @ K.T  # OpenCV's pinhole, by hand
    return image[:, :2] / image[:, 2:]


TRUE = _pose([0.3, -0.2, 0.1], [5.0, -3.0, 500.0])
POINTS = np.random.default_rng(0).uniform(-40.0, 40.0, (120, 3))


def test_the_true_point_among_distractors_restores_the_true_pose():
    # Each pixel's pool: 7 points 6-15 mm off and its true point in a random slot; the starting
    # pose is 2 deg and 12 mm off. The pose must be the true one and every pixel choose its point.
    rng = np.random.default_rng(1)
    offsets = rng.normal(size=(120, 8, 3))
    offsets *= rng.uniform(6.0, 15.0, (120, 8, 1)) / np.linalg.norm(offsets, axis=-1, keepdims=True)
    slot = rng.integers(0, 8, 120)
    offsets[np.arange(120), slot] = 0.0
    pool = POINTS[:, None] + offsets
    start = _pose([0.3 + 0.035, -0.2, 0.1], [8.0, -3.0, 512.0])
    result = rematch_pose(start, _pixels(POINTS, TRUE), pool, K, thresholds_px=(6.0, 3.0, 1.0))
    np.testing.assert_allclose(result.pose, TRUE, atol=1e-6)
    np.testing.assert_array_equal(result.choice, slot)
    assert len(result.inliers) == 120 and result.rounds == 3


def test_a_symmetric_copy_is_chosen_where_the_pose_wants_it():
    # Two-fold symmetry about z: each pixel's pool holds its point and the twin, in a random
    # order (half the pixels list the twin first, as a best match on the wrong copy would). Near
    # the true pose every pixel picks its true point; near the symmetric pose, every one the twin.
    rng = np.random.default_rng(2)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    twin = POINTS @ flip[:3, :3].T
    first = rng.random(120) < 0.5
    pool = np.stack(
        [np.where(first[:, None], twin, POINTS), np.where(first[:, None], POINTS, twin)], 1
    )
    pixels = _pixels(POINTS, TRUE)
    nudge = _pose([0.01, 0.0, -0.01], [1.0, 1.0, 4.0])
    near_true = rematch_pose(nudge @ TRUE, pixels, pool, K)
    np.testing.assert_allclose(near_true.pose, TRUE, atol=1e-6)
    np.testing.assert_array_equal(near_true.choice, first.astype(int))
    near_twin = rematch_pose(nudge @ TRUE @ flip, pixels, pool, K)
    np.testing.assert_allclose(near_twin.pose, TRUE @ flip, atol=1e-6)
    np.testing.assert_array_equal(near_twin.choice, 1 - first.astype(int))


def test_too_few_agreeing_pixels_leave_the_pose_as_it_was():
    start = _pose([0.3, -0.2, 0.1], [60.0, 0.0, 500.0])  # 36 px away from every pixel
    result = rematch_pose(start, _pixels(POINTS, TRUE), POINTS[:, None], K)
    np.testing.assert_array_equal(result.pose, start)
    assert result.rounds == 0 and len(result.inliers) == 0


def test_points_behind_the_camera_are_never_chosen():
    # The pool's first entry sits behind the camera, where its projection hits the pixel exactly
    # (camera coordinates -c for the true point's c): a tie that argmin would give to it.
    behind = -POINTS - 2 * TRUE[:3, 3] @ TRUE[:3, :3]
    np.testing.assert_allclose(_pixels(behind, TRUE), _pixels(POINTS, TRUE))
    pool = np.stack([behind, POINTS], 1)
    result = rematch_pose(TRUE, _pixels(POINTS, TRUE), pool, K)
    assert (result.choice == 1).all()


def test_bad_inputs_are_named():
    pixels = _pixels(POINTS, TRUE)
    with pytest.raises(ValueError, match="pose"):
        rematch_pose(np.full((4, 4), np.nan), pixels, POINTS[:, None], K)
    with pytest.raises(ValueError, match="pixels"):
        rematch_pose(TRUE, pixels[:, :1], POINTS[:, None], K)
    with pytest.raises(ValueError, match="pool"):
        rematch_pose(TRUE, pixels, POINTS[:10, None], K)
    with pytest.raises(ValueError, match="K"):
        rematch_pose(TRUE, pixels, POINTS[:, None], np.eye(4))
    with pytest.raises(ValueError, match="thresholds_px"):
        rematch_pose(TRUE, pixels, POINTS[:, None], K, thresholds_px=(3.0, 0.0))


def test_the_object_space_solve_removes_the_depth_bias_of_noisy_points():
    # Exact pixels of 400 points (spread 20 mm per axis) at 500 mm; the pool holds the points with
    # 4 mm of Gaussian noise. Least squares on the reprojection error shrinks the apparent size by
    # about sigma^2 / s^2 = 4 % and so places the object about 20 mm too far; the object-space
    # error (SQPnP) has the noise on its measured side. Mean over 5 draws.
    true = _pose([0.2, -0.1, 0.3], [0.0, 0.0, 500.0])
    too_far = {False: [], True: []}
    for seed in range(5):
        rng = np.random.default_rng(10 + seed)
        points = rng.normal(0.0, 20.0, (400, 3))
        noisy = (points + rng.normal(0.0, 4.0, points.shape))[:, None]
        pixels = _pixels(points, true)
        for object_space in too_far:
            found = rematch_pose(true, pixels, noisy, K, (1e6,), object_space=object_space)
            too_far[object_space].append(found.pose[2, 3] - 500.0)
    reprojection, object_space = np.mean(too_far[False]), np.mean(too_far[True])
    assert 12.0 < reprojection < 30.0, reprojection
    assert abs(object_space) < 0.25 * reprojection, (object_space, reprojection)


def test_the_object_space_solve_keeps_an_exact_pose():
    result = rematch_pose(TRUE, _pixels(POINTS, TRUE), POINTS[:, None], K, object_space=True)
    np.testing.assert_allclose(result.pose, TRUE, atol=1e-6)
