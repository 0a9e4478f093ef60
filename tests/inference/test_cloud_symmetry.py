import cv2
import numpy as np
import pytest
from synthetic_clouds import box_surface, half_turn_features, smooth_features

from nerffeat_lite.inference.cloud_symmetry import (
    SymmetrySearch,
    chance_agreement,
    find_cloud_symmetry,
    symmetry_axis,
)

SPACING_MM = 3.0


def _annulus() -> tuple[np.ndarray, np.ndarray]:
    """Surface points of a hollow cylinder (radii 30 and 55 mm, height 30 mm, axis z) on a
    ~3 mm grid, and features that depend only on the radius, the height and which face."""
    points, coordinates = [], []
    for radius in np.arange(30.0, 55.1, SPACING_MM):  # the top face
        angles = np.arange(0, 2 * np.pi, SPACING_MM / radius)
        ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
        points.append(np.column_stack([ring, np.full(len(angles), 15.0)]))
        coordinates.append(np.tile([radius / 20, 15.0 / 20, 0.0], (len(angles), 1)))
    for radius, face in ((55.0, 1.0), (30.0, -1.0)):  # the outer and inner walls
        angles = np.arange(0, 2 * np.pi, SPACING_MM / radius)
        for height in np.arange(-15.0, 15.1, SPACING_MM):
            ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
            points.append(np.column_stack([ring, np.full(len(angles), height)]))
            coordinates.append(np.tile([radius / 20, height / 20, face], (len(angles), 1)))
    return np.concatenate(points), smooth_features(np.concatenate(coordinates))


def _moved(points: np.ndarray, rotation: np.ndarray, shift: np.ndarray) -> np.ndarray:
    return points @ rotation.T + shift


TILT = cv2.Rodrigues(np.array([0.4, -0.3, 0.2]))[0]
SHIFT = np.array([12.0, -7.0, 5.0])


def test_a_hollow_cylinders_axis_and_continuous_symmetry_are_found():
    points, features = _annulus()
    found = find_cloud_symmetry(_moved(points, TILT, SHIFT), features)
    true_axis = TILT[:, 2]
    assert np.degrees(np.arccos(min(1.0, abs(found.axis @ true_axis)))) < 1.0
    offset = found.centre - SHIFT  # the found axis passes through the shifted origin
    assert np.linalg.norm(offset - (offset @ true_axis) * true_axis) < 1.0
    assert found.continuous and found.found
    np.testing.assert_allclose(found.turns_deg, np.arange(0.0, 360.0, 5.0))
    assert found.scores.min() > 0.5
    assert found.chord_singular_values[-1] < 0.1 * found.chord_singular_values[1]


def test_a_box_with_features_symmetric_under_a_half_turn_gives_that_turn_only():
    points = box_surface()
    features = half_turn_features(points)
    found = find_cloud_symmetry(_moved(points, TILT, SHIFT), features)
    assert abs(abs(found.axis @ TILT[:, 2]) - 1.0) < 1e-3
    assert not found.continuous
    np.testing.assert_allclose(found.turns_deg, [0.0, 180.0])
    half_turn = found.copies(_moved(points, TILT, SHIFT))[:, 1]
    # the turn maps the cloud onto itself: each turned point lands on a cloud point
    gaps = np.linalg.norm(half_turn[:, None] - _moved(points, TILT, SHIFT)[None], axis=-1)
    assert np.median(gaps.min(axis=1)) < 0.1


def test_an_asymmetric_cloud_has_no_symmetry():
    points = box_surface()
    found = find_cloud_symmetry(points, smooth_features(points / 20))
    np.testing.assert_array_equal(found.turns_deg, [0.0])
    assert not found.found and not found.continuous
    assert found.scores[0] > 0.99  # the identity lands every point on itself


def test_features_that_agree_everywhere_give_no_symmetry():
    # An untrained field: nearly one feature everywhere, so every rotation lands each point on an
    # agreeing one; only the chance correction tells this from a symmetry.
    points = box_surface()
    rng = np.random.default_rng(1)
    features = np.ones((len(points), 12)) + 0.05 * rng.normal(size=(len(points), 12))
    found = find_cloud_symmetry(points, features)
    assert found.chance > 0.99
    assert not found.found


def test_the_chance_level_is_the_share_of_far_pairs_with_agreeing_features():
    # Two features, drawn at random per point: a random partner agrees half the time.
    points = box_surface()
    rng = np.random.default_rng(2)
    classes = rng.integers(0, 2, len(points))
    features = np.eye(12)[classes]
    searched = np.arange(0, len(points), 3)
    chance = chance_agreement(points, features, searched, SymmetrySearch(chance_pairs=200))
    assert abs(chance - 0.5) < 0.02
    distinct = chance_agreement(points, np.eye(len(points)), searched, SymmetrySearch())
    assert distinct == 0.0


def test_copies_rotate_about_the_axis_with_the_identity_first():
    points, features = _annulus()
    found = find_cloud_symmetry(points, features, SymmetrySearch(orbit=8))
    sample = points[::50]
    copies = found.copies(sample)
    assert copies.shape == (len(sample), 8, 3)
    np.testing.assert_allclose(copies[:, 0], sample, atol=1e-9)
    radial = lambda p: np.linalg.norm(np.cross(p - found.centre, found.axis), axis=-1)  # noqa: E731
    np.testing.assert_allclose(radial(copies), radial(sample)[:, None] * np.ones(8), atol=1e-9)
    np.testing.assert_allclose(copies @ found.axis, (sample @ found.axis)[:, None] * np.ones(8))
    np.testing.assert_allclose(found.rotations()[2], cv2.Rodrigues(found.axis * np.pi / 2)[0])


def test_the_axis_is_where_twins_are_turned_about():
    # Exact twins: each point's feature equals that of its 120-degree turn about a known axis.
    rng = np.random.default_rng(3)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    base = rng.uniform(-30, 30, (60, 3))
    turned = (base - SHIFT) @ cv2.Rodrigues(axis * 2 * np.pi / 3)[0].T + SHIFT
    features = rng.normal(size=(60, 12))
    found_axis, on_axis, singular = symmetry_axis(
        np.concatenate([base, turned]), np.concatenate([features, features]), far=0.01, keep=1.0
    )
    assert abs(abs(found_axis @ axis) - 1.0) < 1e-9
    offset = on_axis - SHIFT
    np.testing.assert_allclose(offset - (offset @ axis) * axis, 0.0, atol=1e-9)
    assert singular[-1] < 1e-9 < singular[1]


@pytest.mark.parametrize(
    "settings, named",
    [
        ({"step_deg": 7.0}, "step_deg"),
        ({"step_deg": 360.0}, "step_deg"),
        ({"accept": 0.0}, "accept"),
        ({"far": 1.5}, "far"),
        ({"orbit": 1}, "orbit"),
        ({"reach_spacings": 0.0}, "reach_spacings"),
        ({"max_points": 4}, "max_points"),
        ({"chance_pairs": 0}, "chance_pairs"),
    ],
)
def test_bad_settings_are_named(settings, named):
    with pytest.raises(ValueError, match=named):
        SymmetrySearch(**settings)


def test_bad_clouds_are_named():
    with pytest.raises(ValueError, match="points"):
        find_cloud_symmetry(np.zeros((5, 3)), np.zeros((5, 12)))
    with pytest.raises(ValueError, match="features"):
        find_cloud_symmetry(np.zeros((20, 3)), np.zeros((19, 12)))
