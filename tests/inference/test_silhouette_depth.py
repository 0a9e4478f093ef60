import numpy as np
import pytest

from nerffeat_lite.inference.silhouette_depth import (
    best_distance_scale,
    distance_factors,
    scaled_silhouettes,
)


def _disc(radius: float, centre=(30.0, 25.0), size=64) -> np.ndarray:
    v, u = np.mgrid[:size, :size]
    return ((u - centre[0]) ** 2 + (v - centre[1]) ** 2 <= radius**2).astype(np.float32)


def test_distance_factors_span_the_range_symmetrically_in_log():
    factors = distance_factors(0.15)
    assert factors[0] == pytest.approx(1 / 1.15) and factors[-1] == pytest.approx(1.15)
    assert factors[len(factors) // 2] == pytest.approx(1.0)
    assert np.diff(np.log(factors)).max() <= 0.01 + 1e-12
    np.testing.assert_allclose(np.log(factors), -np.log(factors[::-1]), atol=1e-12)
    assert distance_factors(0.0).tolist() == [1.0]


def test_a_farther_object_shrinks_about_its_centre():
    # Twice as far: the disc's radius halves (area / 4) and its centroid stays at the centre.
    shapes = scaled_silhouettes(_disc(16.0), (30.0, 25.0), np.array([1.0, 2.0, 0.8])) > 0.5
    areas = shapes.sum(axis=(1, 2))
    assert areas[0] == pytest.approx(np.pi * 16**2, rel=0.03)
    assert areas[1] == pytest.approx(np.pi * 8**2, rel=0.05)
    assert areas[2] == pytest.approx(np.pi * 20**2, rel=0.03)
    v, u = np.nonzero(shapes[1])
    assert (u.mean(), v.mean()) == pytest.approx((30.0, 25.0), abs=0.2)


def test_the_best_factor_undoes_a_distance_error():
    # The mask shows the disc 10 % farther (radius / 1.1) than the rendered silhouette.
    scales = distance_factors(0.2)
    scale, iou = best_distance_scale(_disc(16.0), _disc(16.0 / 1.1) > 0, (30.0, 25.0), scales)
    assert scale == pytest.approx(1.1, abs=0.012)
    assert iou > 0.95


def test_a_fitting_silhouette_keeps_the_distance():
    scales = np.exp(np.linspace(-0.1, 0.1, 21))
    scale, iou = best_distance_scale(_disc(16.0), _disc(16.0) > 0, (30.0, 25.0), scales)
    assert scale == 1.0 and iou == 1.0


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="positive factors"):
        scaled_silhouettes(_disc(5.0), (30.0, 25.0), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="differ"):
        best_distance_scale(_disc(5.0), np.zeros((8, 8), bool), (3.0, 3.0), np.ones(1))
