"""BOP pose errors (ADD, ADD-S, MSSD, MSPD) against hand-computed cases."""

import math

import numpy as np
import pytest

from nerffeat_lite.bop.models import ModelInfo
from nerffeat_lite.evaluation.metrics import (
    add,
    adds,
    mspd,
    mssd,
    pose_errors,
    symmetry_transforms,
)

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
Z_AXIS = np.array([0.0, 0.0, 1.0])
# A box's 8 corners, half-extents 30 x 20 x 10 mm.
BOX = np.array([[x, y, z] for x in (-30, 30) for y in (-20, 20) for z in (-10, 10)], float)


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def homogeneous(R, t=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def info(discrete=(), continuous=(), diameter=100.0):
    return ModelInfo(diameter, np.array(discrete, float).reshape(-1, 4, 4), list(continuous))


def ring(radius, n, heights=(0.0,), centre=(0.0, 0.0)):
    angles = np.arange(n) * 2 * np.pi / n
    return np.array(
        [
            [centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), h]
            for h in heights
            for a in angles
        ]
    )


R_GT = rot_x(0.3) @ rot_z(0.4)
T_GT = np.array([10.0, -5.0, 500.0])


def test_identity_estimate_has_zero_errors():
    e = pose_errors(R_GT, T_GT, R_GT, T_GT, BOX, K, info(continuous=[(Z_AXIS, np.zeros(3))]))
    np.testing.assert_allclose([e.add, e.adds, e.mssd, e.mspd], 0.0, atol=1e-9)


def test_pure_translation_error_3_4_0():
    t_est = T_GT + [3.0, 4.0, 0.0]
    assert add(R_GT, t_est, R_GT, T_GT, BOX) == pytest.approx(5.0, abs=1e-12)
    assert adds(R_GT, t_est, R_GT, T_GT, BOX) <= 5.0 + 1e-12
    for symmetries in (
        symmetry_transforms(info()),
        [homogeneous(np.eye(3)), homogeneous(rot_z(np.pi))],
    ):
        assert mssd(R_GT, t_est, R_GT, T_GT, BOX, symmetries) == pytest.approx(5.0, abs=1e-12)


def test_half_turn_of_a_box_with_that_symmetry():
    box = info(discrete=[homogeneous(rot_z(np.pi)).ravel()])
    R_est = R_GT @ rot_z(np.pi)  # every corner (x, y, z) lands on (-x, -y, z)
    expected_add = 2 * math.sqrt(30**2 + 20**2)  # 72.11 mm for every corner
    assert add(R_est, T_GT, R_GT, T_GT, BOX) == pytest.approx(expected_add, rel=1e-12)
    assert adds(R_est, T_GT, R_GT, T_GT, BOX) == pytest.approx(0.0, abs=1e-9)
    errors = pose_errors(R_est, T_GT, R_GT, T_GT, BOX, K, box)
    assert errors.mssd == pytest.approx(0.0, abs=1e-9)
    assert errors.mspd == pytest.approx(0.0, abs=1e-9)
    # Without the symmetry listed, MSSD is the corner distance (all corners move equally far).
    plain = symmetry_transforms(info())
    assert mssd(R_est, T_GT, R_GT, T_GT, BOX, plain) == pytest.approx(expected_add, rel=1e-12)


def test_continuous_symmetry_bounded_by_discretisation():
    radius, angle = 50.0, 0.3
    points = ring(radius, 60, heights=(0.0, 20.0))  # a cylinder's two rims
    cylinder = info(continuous=[(Z_AXIS, np.zeros(3))])
    symmetries = symmetry_transforms(cylinder)
    step = 2 * np.pi / 629  # ceil(2 pi / 0.01) = 629 rotations
    assert len(symmetries) == 629
    R_est = rot_z(angle)
    t = np.array([0.0, 0.0, 500.0])
    assert add(R_est, t, np.eye(3), t, points) == pytest.approx(2 * radius * math.sin(0.15))
    # Nearest rotation k * step to 0.3 rad is k = 30; the points are all at radius r.
    residual = abs(angle - 30 * step)
    error = mssd(R_est, t, np.eye(3), t, points, symmetries)
    assert error == pytest.approx(2 * radius * math.sin(residual / 2), rel=1e-9)
    assert error <= 2 * radius * math.sin(step / 4) + 1e-12 < radius * 0.01
    # ADD-S: nearest estimated rim point is 0.3 - 3 (2 pi / 60) = -0.0142 rad away.
    gap = abs(angle - 3 * 2 * np.pi / 60)
    expected = 2 * radius * math.sin(gap / 2)
    assert adds(R_est, t, np.eye(3), t, points) == pytest.approx(expected, rel=1e-9)


def test_continuous_symmetry_about_an_offset_axis():
    centre = np.array([10.0, -5.0, 0.0])
    points = ring(40.0, 36, centre=centre[:2])
    symmetries = symmetry_transforms(info(continuous=[(2 * Z_AXIS, centre)]))  # axis normalised
    angle = 2 * np.pi * 100 / 629  # exactly one of the discretised rotations
    R_est = rot_z(angle)
    t_est = T_GT + R_GT @ (centre - R_est @ centre)  # the rim turned about its own centre
    R_est = R_GT @ R_est
    assert add(R_est, t_est, R_GT, T_GT, points) > 10.0
    assert mssd(R_est, t_est, R_GT, T_GT, points, symmetries) == pytest.approx(0.0, abs=1e-9)


def test_symmetry_transforms_layout():
    assert np.array_equal(symmetry_transforms(info()), np.eye(4)[None])
    half = homogeneous(rot_z(np.pi), (1.0, 2.0, 0.0))
    discrete = symmetry_transforms(info(discrete=[half.ravel()]))
    np.testing.assert_array_equal(discrete, [np.eye(4), half])
    # BOP's max_sym_disc_step = 0.01 (diameter fraction) is ceil(pi / 0.01) = 315 steps.
    assert len(symmetry_transforms(info(continuous=[(Z_AXIS, np.zeros(3))]), 0.02)) == 315
    both = symmetry_transforms(info(discrete=[half.ravel()], continuous=[(Z_AXIS, np.zeros(3))]))
    assert both.shape == (2 * 629, 4, 4)
    np.testing.assert_allclose(both[0], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(both[629], half, atol=1e-15)  # continuous k = 0 after discrete
    C1 = homogeneous(rot_z(2 * np.pi / 629))
    np.testing.assert_allclose(both[630], C1 @ half, atol=1e-12)  # C D, as BOP
    rotations = both[:, :3, :3]
    np.testing.assert_allclose(
        rotations @ rotations.transpose(0, 2, 1),
        np.broadcast_to(np.eye(3), rotations.shape),
        atol=1e-12,
    )


def test_mspd_of_a_sideways_shift_is_f_d_over_z():
    square = np.array(
        [[-20.0, -20.0, 0.0], [20.0, -20.0, 0.0], [20.0, 20.0, 0.0], [-20.0, 20.0, 0.0]]
    )
    f, d, Z = 500.0, 4.0, 400.0
    t_gt = np.array([[0.0], [0.0], [Z]])  # (3, 1) accepted
    t_est = np.array([d, 0.0, Z])
    symmetries = symmetry_transforms(info())
    assert mspd(np.eye(3), t_est, np.eye(3), t_gt, square, K, symmetries) == pytest.approx(
        f * d / Z
    )


def test_adds_averages_over_ground_truth_points():
    points = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 30.0, 5.0], [7.0, -4.0, 2.0]])
    R_est, t_est = rot_z(0.7) @ rot_x(-0.2), np.array([1.0, 2.0, 3.0])
    est = points @ R_est.T + t_est
    t_gt = np.array([2.0, -1.0, 4.0])
    gt = points @ R_GT.T + t_gt
    expected = np.mean([np.min(np.linalg.norm(est - q, axis=1)) for q in gt])
    assert adds(R_est, t_est, R_GT, t_gt, points) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: add(np.eye(3)[:2], T_GT, R_GT, T_GT, BOX), "R_est"),
        (lambda: add(R_GT, T_GT, R_GT, np.zeros(4), BOX), "t_gt"),
        (lambda: adds(R_GT, np.zeros((1, 3)), R_GT, T_GT, BOX), "t_est"),
        (lambda: add(R_GT, T_GT, R_GT, T_GT, BOX[:, :2]), "points"),
        (lambda: mssd(R_GT, T_GT, R_GT, T_GT, BOX, np.eye(4)), "symmetries"),
        (lambda: mspd(R_GT, T_GT, R_GT, T_GT, BOX, K[:2], np.eye(4)[None]), "K"),
        (lambda: mspd(R_GT, T_GT, np.eye(4), T_GT, BOX, K, np.eye(4)[None]), "R_gt"),
        (lambda: symmetry_transforms(info(), 0.0), "max_step_rad"),
    ],
)
def test_bad_arguments_raise_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=name):
        call()
