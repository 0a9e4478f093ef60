import numpy as np
import pytest

from nerffeat_lite.evaluation.symmetry_bias import symmetry_consistency, true_object_points
from nerffeat_lite.geometry.crops import SquareCrop
from nerffeat_lite.inference.prediction import PosePrediction

# A 180 degree rotation about z (the brick's kind of symmetry), identity first.
FLIP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])
SYMMETRIES = np.stack([np.eye(4), FLIP_Z])


def _surface_points(count=200, seed=0):
    """Points on the +x half of a 100 x 40 x 20 mm box's top face: far from their flipped copies."""
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(20, 50, count), rng.uniform(-20, 20, count), np.full(count, 10.0)]
    )


def _apply(T, points):
    return points @ T[:3, :3].T + T[:3, 3]


def test_all_matches_on_the_true_points():
    true = _surface_points()
    result = symmetry_consistency(true, true, SYMMETRIES, threshold=5.0)
    assert (result.identity, result.any, result.single, result.best) == (1.0, 1.0, 1.0, 0)


def test_all_matches_on_the_symmetric_copy_are_one_configuration():
    true = _surface_points()
    result = symmetry_consistency(_apply(FLIP_Z, true), true, SYMMETRIES, threshold=5.0)
    assert (result.identity, result.any, result.single, result.best) == (0.0, 1.0, 1.0, 1)


def test_mixed_configurations_are_correct_per_pixel_but_not_as_one():
    true = _surface_points()
    matched = true.copy()
    matched[:50] = _apply(FLIP_Z, true[:50])
    result = symmetry_consistency(matched, true, SYMMETRIES, threshold=5.0)
    assert result.any == 1.0
    assert result.single == pytest.approx(0.75) and result.best == 0
    assert result.identity == pytest.approx(0.75)
    assert result.pixel_class.tolist() == [1] * 50 + [0] * 150


def test_averaged_configurations_match_nothing():
    true = _surface_points()
    averaged = (true + _apply(FLIP_Z, true)) / 2  # what a regression pulled both ways learns
    result = symmetry_consistency(averaged, true, SYMMETRIES, threshold=5.0)
    assert (result.identity, result.any, result.single) == (0.0, 0.0, 0.0)
    assert result.count == len(true)
    assert (result.pixel_class == 2).all()


def test_bad_shapes():
    with pytest.raises(ValueError, match="matched and true"):
        symmetry_consistency(np.zeros((3, 3)), np.zeros((4, 3)), SYMMETRIES, 1.0)
    with pytest.raises(ValueError, match="symmetries"):
        symmetry_consistency(np.zeros((3, 3)), np.zeros((3, 3)), np.eye(4), 1.0)


def test_true_points_back_project_the_depth_through_the_crop():
    K = np.array([[100.0, 0, 40], [0, 100.0, 30], [0, 0, 1]])
    T = np.eye(4)
    T[:3, 3] = [5.0, -3.0, 0.0]  # object origin 5 mm right of and 3 mm above the camera's
    depth = np.zeros((60, 80))
    depth[20:40, 30:50] = 500.0
    crop = SquareCrop(center=(40.0, 30.0), side=40.0, size=20)  # 2x downsampling
    pixels = np.array([[10.0, 10.0], [0.0, 0.0]])  # crop centre-ish (inside), corner (no depth)
    prediction = PosePrediction(
        True, T, 1.0, crop, None, pixels, np.zeros((2, 3)), np.arange(2), 0.0, {}
    )
    points, known = true_object_points(prediction, depth, K, T)
    assert known.tolist() == [True, False]
    source = np.linalg.solve(crop.matrix, [10.0, 10.0, 1.0])  # crop pixel -> source pixel
    camera = 500.0 * np.linalg.solve(K, source / source[2])
    np.testing.assert_allclose(points[0], camera - T[:3, 3], atol=1e-9)
