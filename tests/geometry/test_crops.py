import cv2
import numpy as np
import pytest

from nerffeat_lite.geometry.crops import SquareCrop, crop_image, crop_mask, square_crop_around_mask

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


def test_an_enlarged_mask_edge_lies_half_way_between_the_source_pixels():
    mask = np.zeros((40, 40), bool)
    mask[:, :21] = True  # columns 0..20: the edge lies at u = 20.5 in source pixels
    crop = SquareCrop(center=(20.13, 20.0), side=10.0, size=30)  # 3x enlargement
    source_u = (np.arange(30) - 14.5) / 3.0 + 20.13  # crop column centres in source pixels
    cropped = crop_mask(mask, crop)
    assert cropped.dtype == bool
    np.testing.assert_array_equal(cropped, np.broadcast_to(source_u < 20.5, (30, 30)))


def test_a_mask_crop_at_scale_one_is_the_source_window():
    mask = np.random.default_rng(3).random((40, 40)) > 0.5
    crop = SquareCrop(center=(19.5, 19.5), side=16.0, size=16)  # pixels 12..27, scale 1
    np.testing.assert_array_equal(crop_mask(mask, crop), mask[12:28, 12:28])


def test_enlarged_discs_are_closer_to_the_true_discs_than_with_nearest_sampling():
    rng = np.random.default_rng(0)
    crop = SquareCrop(center=(20.0, 20.0), side=30.0, size=64)  # enlarged 64 / 30 times
    source = (np.arange(64) - 31.5) * (30.0 / 64) + 20.0  # crop pixel centres in source pixels
    v, u = np.mgrid[0:40, 0:40]
    gains = []
    for _ in range(20):
        centre, radius = rng.uniform(18.0, 22.0, 2), rng.uniform(6.0, 12.0)
        mask = np.hypot(u - centre[0], v - centre[1]) < radius  # sampled at the source pixels
        truth = np.hypot(source[None, :] - centre[0], source[:, None] - centre[1]) < radius

        def iou(a, truth=truth):
            return (a & truth).sum() / (a | truth).sum()

        gains.append(iou(crop_mask(mask, crop)) - iou(crop_image(mask, crop, nearest=True)))
    assert min(gains) > 0 and np.mean(gains) > 0.01
