"""Checks of notebook 05's exercises: symmetric objects, their pose errors and their symmetries.

- 05.1 ADD, ADD-S and MSSD of a pose rotated by a symmetry of the object (`check_pose_errors`).
- 05.2 The mean of a point's symmetric copies, where a coordinate regression is pulled
  (`check_mean_of_copies`).
- 05.3 Finding the turns that map a point set onto itself (`half_turn_toy`, `check_turn_scores`).

Each check runs the learner's function on inputs of its own and compares with the package's
metrics (`nerffeat_lite.evaluation.metrics`), a k-d tree, or a closed form.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
from scipy.spatial import cKDTree

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.evaluation import metrics

__all__ = [
    "box_points",
    "box_symmetries",
    "check_mean_of_copies",
    "check_pose_errors",
    "check_turn_scores",
    "half_turn_toy",
    "rotation",
]


def rotation(axis, degrees: float) -> np.ndarray:
    """``(3, 3)`` rotation by ``degrees`` about the unit vector along ``axis`` (right-handed)."""
    axis = np.asarray(axis, dtype=np.float64)
    return cv2.Rodrigues(axis / np.linalg.norm(axis) * np.radians(degrees))[0]


def _transform(R: np.ndarray, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def box_points(size=(80.0, 40.0, 20.0), spacing: float = 5.0) -> np.ndarray:
    """``(N, 3)`` points (mm) on the surface of a box centred at the origin, on a regular grid:
    the set maps onto itself under the box's three half-turns."""
    axes = [np.arange(-s / 2, s / 2 + 1e-9, spacing) for s in size]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    on_face = np.isclose(np.abs(grid), np.asarray(size) / 2).any(axis=1)
    return grid[on_face]


def box_symmetries() -> np.ndarray:
    """``(4, 4, 4)`` the identity and the half-turns about x, y and z (a box's symmetries)."""
    return np.stack([np.eye(4)] + [_transform(rotation(axis, 180.0)) for axis in np.eye(3)])


def _call(name: str, function: Callable, *args) -> float:
    value = function(*args)
    if np.ndim(value) != 0:
        raise AssertionError(f"{name} must return one number (mm), got shape {np.shape(value)}")
    return float(value)


def check_pose_errors(add_mm: Callable, adds_mm: Callable, mssd_mm: Callable) -> None:
    """Exercise 05.1: ``add_mm(R_est, t_est, R_gt, t_gt, points)``, ``adds_mm`` (same arguments)
    and ``mssd_mm(R_est, t_est, R_gt, t_gt, points, symmetries)``, all in mm (the arguments of
    `nerffeat_lite.evaluation.metrics`).

    Compared with `nerffeat_lite.evaluation.metrics` on a generic estimate, and with the closed
    forms for an estimate rotated by the box's half-turn about z: ADD is twice the mean distance
    of the points from the z axis, ADD-S and MSSD (over the box's symmetries) are 0, MSSD over the
    identity alone is twice the largest distance from the axis.
    """
    points = box_points()
    symmetries = box_symmetries()
    R_gt, t_gt = rotation((1.0, 2.0, 0.5), 70.0), np.array([10.0, -20.0, 500.0])
    generic = (rotation((0.3, -1.0, 0.2), 12.0) @ R_gt, t_gt + np.array([6.0, -2.0, 9.0]))
    for label, (R_est, t_est) in (("a generic estimate", generic),):
        args = (R_est, t_est, R_gt, t_gt, points)
        assert_close(f"ADD of {label}", _call("add_mm", add_mm, *args), metrics.add(*args))
        assert_close(
            f"ADD-S of {label} (mean over the true-pose points of the distance to the nearest "
            "estimated-pose point)",
            _call("adds_mm", adds_mm, *args),
            metrics.adds(*args),
        )
        assert_close(
            f"MSSD of {label} (the largest point distance, minimised over the symmetries)",
            _call("mssd_mm", mssd_mm, *args, symmetries),
            metrics.mssd(*args, symmetries),
        )
    R_sym = R_gt @ rotation((0.0, 0.0, 1.0), 180.0)
    args = (R_sym, t_gt, R_gt, t_gt, points)
    from_axis = np.linalg.norm(points[:, :2], axis=1)
    add, adds = _call("add_mm", add_mm, *args), _call("adds_mm", adds_mm, *args)
    assert_close("ADD of the pose turned by the half-turn about z", add, 2.0 * from_axis.mean())
    assert_close(
        "ADD-S of the pose turned by a symmetry (every turned point lands on a model point)",
        adds,
        0.0,
        atol=1e-6,
    )
    assert_close(
        "MSSD over the box's symmetries of the pose turned by one of them",
        _call("mssd_mm", mssd_mm, *args, symmetries),
        0.0,
        atol=1e-6,
    )
    assert_close(
        "MSSD over the identity alone (no symmetry: the largest point distance)",
        _call("mssd_mm", mssd_mm, *args, symmetries[:1]),
        2.0 * from_axis.max(),
    )
    passed("05.1", f"the half-turned pose has ADD {add:.1f} mm, ADD-S and MSSD 0 mm")


def check_mean_of_copies(mean_of_copies: Callable) -> None:
    """Exercise 05.2: ``mean_of_copies(point, symmetries)`` -> ``(3,)`` the mean of the point's
    images ``R_s x + t_s`` over the ``(S, 4, 4)`` transforms.

    Closed forms: under a box's half-turns every point's copies average to the centre; under
    the turns about an axis, to the point's projection onto the axis; with a flip added (the
    ring), to the centre again.
    """
    rng = np.random.default_rng(5)
    turns = np.stack([_transform(rotation((0.0, 0.0, 1.0), a)) for a in np.arange(0.0, 360.0, 5.0)])
    offset = np.array([3.0, -4.0, 0.0])  # the axis through (3, -4, 0) along z
    shifted = turns.copy()
    shifted[:, :3, 3] = offset - turns[:, :3, :3] @ offset
    flip = _transform(rotation((1.0, 0.0, 0.0), 180.0))
    ring = np.concatenate([turns, turns @ flip])
    for point in rng.uniform(-40.0, 40.0, (3, 3)):
        got = np.asarray(mean_of_copies(point, box_symmetries()), dtype=np.float64)
        assert_close("mean of a point's copies under the box's half-turns", got, np.zeros(3))
        expected = np.array([offset[0], offset[1], point[2]])
        assert_close(
            "mean of a point's copies under the turns about an axis (its foot on the axis)",
            mean_of_copies(point, shifted),
            expected,
            atol=1e-6,
        )
        assert_close(
            "mean of a point's copies under turns and a flip (the ring)",
            mean_of_copies(point, ring),
            np.zeros(3),
            atol=1e-6,
        )
    passed("05.2", "a point's copies average to the centre (brick, ring) or to the axis")


def half_turn_toy() -> np.ndarray:
    """``(N, 3)`` exercise 05.3's point set (mm): a plate with two opposite corner blocks, which
    maps onto itself under a half-turn about z and under no other turn about z."""
    plate = box_points((80.0, 40.0, 10.0), 5.0)
    block = box_points((10.0, 10.0, 10.0), 5.0)
    corner = np.array([30.0, 10.0, 10.0])
    points = np.concatenate([plate, block + corner, block - corner * [1.0, 1.0, -1.0]])
    return np.unique(points.round(6), axis=0)


def _reference_scores(points, axis, angles_deg, reach) -> np.ndarray:
    tree = cKDTree(points)
    scores = []
    for angle in angles_deg:
        moved = points @ rotation(axis, angle).T
        distance, _ = tree.query(moved, distance_upper_bound=reach)
        scores.append(np.isfinite(distance).mean())
    return np.array(scores)


def check_turn_scores(turn_scores: Callable, found_turns) -> None:
    """Exercise 05.3: ``turn_scores(points, axis, angles_deg, reach)`` -> ``(A,)`` the fraction of
    the points that each rotation about the axis through the origin moves to within ``reach``
    of a point of the set; ``found_turns``: the angles of `half_turn_toy` about z that score at
    least 0.95.

    Compared with a k-d tree query on the toy and on a square prism (four quarter-turns).
    """
    angles = np.arange(0.0, 360.0, 15.0)
    square = box_points((40.0, 40.0, 10.0), 5.0)
    for label, points, axis in (
        ("the exercise's toy about z", half_turn_toy(), (0.0, 0.0, 1.0)),
        ("a square prism about z", square, (0.0, 0.0, 1.0)),
        ("the exercise's toy about x", half_turn_toy(), (1.0, 0.0, 0.0)),
    ):
        expected = _reference_scores(points, axis, angles, 1.0)
        got = np.asarray(turn_scores(points, np.asarray(axis), angles, 1.0), dtype=np.float64)
        assert_close(
            f"scores on {label} (rotate about the axis through the origin, then count the points "
            "with a point of the set within reach)",
            got,
            expected,
            atol=1e-9,
        )
    found = np.sort(np.asarray(found_turns, dtype=np.float64).ravel())
    if found.shape != (2,) or not np.allclose(found, [0.0, 180.0]):
        raise AssertionError(
            f"found turns {found.tolist()}: the toy maps onto itself under the identity and the "
            "half-turn about z only; keep the angles whose score is at least 0.95"
        )
    passed("05.3", "the toy maps onto itself at 0 and 180 degrees about z")
