import numpy as np
import pytest
from scipy.spatial import cKDTree

from nerffeat_lite.course.checks import lesson05


def _add(R_est, t_est, R_gt, t_gt, points):
    return np.linalg.norm(points @ (R_est - R_gt).T + (t_est - t_gt), axis=1).mean()


def _adds(R_est, t_est, R_gt, t_gt, points):
    estimated, true = points @ R_est.T + t_est, points @ R_gt.T + t_gt
    return np.linalg.norm(true[:, None] - estimated[None], axis=-1).min(axis=1).mean()


def _mssd(R_est, t_est, R_gt, t_gt, points, symmetries):
    estimated = points @ R_est.T + t_est
    worst = [
        np.linalg.norm(
            estimated - ((points @ S[:3, :3].T + S[:3, 3]) @ R_gt.T + t_gt), axis=1
        ).max()
        for S in symmetries
    ]
    return min(worst)


def test_pose_errors_pass_with_the_definitions(capsys):
    lesson05.check_pose_errors(_add, _adds, _mssd)
    assert capsys.readouterr().out.startswith("Exercise 05.1 passed")


def _adds_estimate_side(R_est, t_est, R_gt, t_gt, points):
    # The mean over the estimated points instead: a mix-up that differs on a generic pose.
    estimated, true = points @ R_est.T + t_est, points @ R_gt.T + t_gt
    return np.linalg.norm(estimated[:, None] - true[None], axis=-1).min(axis=1).mean()


def _mssd_mean(R_est, t_est, R_gt, t_gt, points, symmetries):
    # The mean distance instead of the largest one.
    estimated = points @ R_est.T + t_est
    return min(
        np.linalg.norm(
            estimated - ((points @ S[:3, :3].T + S[:3, 3]) @ R_gt.T + t_gt), axis=1
        ).mean()
        for S in symmetries
    )


@pytest.mark.parametrize(
    "functions, message",
    [
        ((_add, _add, _mssd), "ADD-S of a generic estimate"),
        ((_add, _adds_estimate_side, _mssd), "ADD-S of a generic estimate"),
        ((_add, _adds, _mssd_mean), "MSSD of a generic estimate"),
        ((_add, _adds, lambda *args: _mssd(*args[:5], args[5][:1])), "MSSD over the box"),
    ],
)
def test_pose_errors_catch_wrong_definitions(functions, message):
    with pytest.raises(AssertionError, match=message):
        lesson05.check_pose_errors(*functions)


def _mean_of_copies(point, symmetries):
    return (symmetries[:, :3, :3] @ point + symmetries[:, :3, 3]).mean(axis=0)


def test_mean_of_copies_passes_and_catches_wrong_answers(capsys):
    lesson05.check_mean_of_copies(_mean_of_copies)
    assert capsys.readouterr().out.startswith("Exercise 05.2 passed")
    with pytest.raises(AssertionError, match="half-turns"):
        lesson05.check_mean_of_copies(lambda point, symmetries: point)
    with pytest.raises(AssertionError, match="about an axis"):
        # Rotations only: misses the translations of an axis away from the origin.
        lesson05.check_mean_of_copies(lambda p, s: (s[:, :3, :3] @ p).mean(axis=0))


def _turn_scores(points, axis, angles_deg, reach):
    tree = cKDTree(points)
    scores = []
    for angle in angles_deg:
        moved = points @ lesson05.rotation(axis, angle).T
        scores.append((tree.query(moved)[0] <= reach).mean())
    return np.array(scores)


def test_turn_scores_pass_and_catch_wrong_answers(capsys):
    angles = np.arange(0.0, 360.0, 5.0)
    scores = _turn_scores(lesson05.half_turn_toy(), np.array([0.0, 0.0, 1.0]), angles, 1.0)
    lesson05.check_turn_scores(_turn_scores, angles[scores >= 0.95])
    assert capsys.readouterr().out.startswith("Exercise 05.3 passed")
    with pytest.raises(AssertionError, match="found turns"):
        lesson05.check_turn_scores(_turn_scores, [0.0])
    with pytest.raises(AssertionError, match="scores on"):
        # Rotating the opposite way is the same on these sets; moving the points away is not.
        lesson05.check_turn_scores(
            lambda p, axis, a, r: _turn_scores(p + 3.0, axis, a, r), [0.0, 180.0]
        )


def test_the_toy_is_symmetric_under_the_half_turn_about_z_only():
    points = lesson05.half_turn_toy()
    for axis, angle, symmetric in (
        ((0, 0, 1), 180.0, True),
        ((0, 0, 1), 90.0, False),
        ((1, 0, 0), 180.0, False),
        ((0, 1, 0), 180.0, False),
    ):
        moved = points @ lesson05.rotation(axis, angle).T
        assert (cKDTree(points).query(moved)[0].max() < 1e-6) == symmetric
