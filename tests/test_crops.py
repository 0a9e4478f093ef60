import cv2
import numpy as np
import pytest

from nerffeat_lite.crops import SquareCrop, crop_image, square_crop_around_mask

K = np.array([[300.0, 0.0, 330.2], [0.0, 301.0, 242.7], [0.0, 0.0, 1.0]])


def project(K, points):
    image = points @ K.T
    return image[:, :2] / image[:, 2:]


def test_crop_intrinsics_reproject_like_the_crop_matrix():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(40, 3)) * 30 + [0, 0, 500]
    crop = SquareCrop(center=(301.5, 260.0), side=173.0, size=64)
    in_source = project(K, points)
    homogeneous = np.c_[in_source, np.ones(len(points))] @ crop.matrix.T
    np.testing.assert_allclose(project(crop.intrinsics(K), points), homogeneous[:, :2], atol=1e-9)


def test_crop_window_edges_map_to_crop_edges():
    crop = SquareCrop(center=(50.0, 40.0), side=20.0, size=64)
    corners = np.array([[40.0, 30.0, 1.0], [60.0, 50.0, 1.0]]) @ crop.matrix.T
    np.testing.assert_allclose(corners[:, :2], [[-0.5, -0.5], [63.5, 63.5]])


def test_crop_image_puts_a_pixel_where_the_matrix_says():
    image = np.zeros((120, 160), np.float32)
    image[70, 90] = 1.0  # row 70, column 90
    crop = SquareCrop(center=(88.5, 66.5), side=16.0, size=16)  # scale 1: an integer shift
    out = crop_image(image, crop)
    u, v, _ = crop.matrix @ [90.0, 70.0, 1.0]
    assert np.unravel_index(out.argmax(), out.shape) == (round(v), round(u))


def test_crop_image_matches_cv2_remap_independently():
    rng = np.random.default_rng(1)
    image = rng.uniform(size=(48, 64)).astype(np.float32)
    crop = SquareCrop(center=(30.3, 21.7), side=25.0, size=32)
    inverse = np.linalg.inv(crop.matrix)
    ys, xs = np.mgrid[0:32, 0:32].astype(np.float32)
    source = np.stack([xs, ys, np.ones_like(xs)], -1) @ inverse.T
    expected = cv2.remap(
        image,
        source[..., 0].astype(np.float32),
        source[..., 1].astype(np.float32),
        cv2.INTER_LINEAR,
    )
    np.testing.assert_allclose(crop_image(image, crop), expected, atol=2e-3)


def test_square_crop_around_mask_centres_the_box_with_margin():
    mask = np.zeros((120, 160), bool)
    mask[20:41, 100:131] = True  # 21 rows x 31 columns
    crop = square_crop_around_mask(mask, size=64, margin=1.5)
    assert crop.center == (115.0, 30.0)
    assert crop.side == pytest.approx(31 * 1.5)
    cropped = crop_image(mask, crop, nearest=True)
    assert cropped.dtype == bool
    rows = np.flatnonzero(cropped.any(axis=1))
    cols = np.flatnonzero(cropped.any(axis=0))
    assert abs((cols[0] + cols[-1]) / 2 - 31.5) <= 1 and abs((rows[0] + rows[-1]) / 2 - 31.5) <= 1


def test_empty_mask_is_rejected():
    with pytest.raises(ValueError, match="empty"):
        square_crop_around_mask(np.zeros((4, 4), bool), size=8)
