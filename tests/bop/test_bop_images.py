"""load_rgb, load_mask, load_depth on single files."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from nerffeat_lite.bop import BopError, load_depth, load_mask, load_rgb


def test_rgb_is_in_rgb_order(tmp_path):
    path = tmp_path / "red.png"
    bgr = np.zeros((4, 6, 3), np.uint8)
    bgr[..., 2] = 255  # red in OpenCV's BGR order
    assert cv2.imwrite(str(path), bgr)
    rgb = load_rgb(path)
    assert rgb.shape == (4, 6, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 0], [255, 0, 0])


def test_grey_rgb_is_expanded(tmp_path):
    path = tmp_path / "grey.png"
    assert cv2.imwrite(str(path), np.full((4, 6), 7, np.uint8))
    np.testing.assert_array_equal(load_rgb(path), np.full((4, 6, 3), 7, np.uint8))


def test_mask_is_bool(tmp_path):
    path = tmp_path / "mask.png"
    values = np.array([[0, 255], [255, 0]], np.uint8)
    assert cv2.imwrite(str(path), values)
    mask = load_mask(path)
    assert mask.dtype == bool
    np.testing.assert_array_equal(mask, values == 255)


@pytest.mark.parametrize(
    ("image", "words"),
    [
        (np.array([[0, 1], [1, 0]], np.uint8), "values must be 0 or 255, found 1"),
        (np.zeros((2, 2, 3), np.uint8), "single-channel uint8"),
        (np.zeros((2, 2), np.uint16), "single-channel uint8"),
    ],
)
def test_bad_mask(tmp_path, image, words, assert_bop_error):
    path = tmp_path / "mask.png"
    assert cv2.imwrite(str(path), image)
    with pytest.raises(BopError) as error:
        load_mask(path)
    assert_bop_error(error, path, words)


def test_depth_in_millimetres(tmp_path):
    path = tmp_path / "depth.png"
    raw = np.array([[0, 1], [1234, 65535]], np.uint16)
    assert cv2.imwrite(str(path), raw)
    depth = load_depth(path, 0.1)
    assert depth.dtype == np.float32
    np.testing.assert_array_equal(depth, (raw * 0.1).astype(np.float32))


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), None])
def test_bad_depth_scale(tmp_path, scale, assert_bop_error):
    path = tmp_path / "depth.png"
    assert cv2.imwrite(str(path), np.zeros((2, 2), np.uint16))
    with pytest.raises(BopError) as error:
        load_depth(path, scale)
    assert_bop_error(error, path, "depth_scale must be")


@pytest.mark.parametrize("loader", [load_rgb, load_mask, lambda path: load_depth(path, 1.0)])
def test_missing_empty_and_foreign_files(tmp_path, loader, assert_bop_error):
    missing = tmp_path / "missing.png"
    with pytest.raises(BopError) as error:
        loader(missing)
    assert_bop_error(error, missing, "missing file")
    for name, data in (("empty.png", b""), ("text.png", b"not an image at all")):
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(BopError) as error:
            loader(path)
        assert_bop_error(error, path, "cannot decode")


def test_truncated_jpg(tmp_path, assert_bop_error):
    path = tmp_path / "cut.jpg"
    rng = np.random.default_rng(0)
    assert cv2.imwrite(str(path), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(BopError) as error:
        load_rgb(path)
    assert_bop_error(error, path, "cannot decode")
