import cv2
import numpy as np
import pytest

from data_synth.backgrounds import OCCLUDER_MARGIN_MM, place_occluder, random_background


def _disk_mask(width=64, height=48, radius=14) -> np.ndarray:
    mask = np.zeros((height, width), np.uint8)
    cv2.circle(mask, (30, 22), radius, 1, thickness=-1)
    return mask.astype(bool)


def test_background_is_varied_and_in_range():
    image = random_background(np.random.default_rng(0), 64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.float64
    assert image.min() >= 0.0 and image.max() <= 1.0
    assert np.all(image.std(axis=(0, 1)) > 0.05)
    # Shapes give sharp edges on top of the smooth noise.
    assert np.abs(np.diff(image, axis=1)).max() > 0.2


def test_background_depends_only_on_the_generator():
    first = random_background(np.random.default_rng(3), 40, 30)
    np.testing.assert_array_equal(first, random_background(np.random.default_rng(3), 40, 30))
    assert not np.array_equal(first, random_background(np.random.default_rng(4), 40, 30))


@pytest.mark.parametrize("seed", range(10))
def test_occluder_leaves_half_to_seventy_percent_visible(seed):
    mask = _disk_mask()
    depth = np.where(mask, 400.0 + np.arange(64)[None, :], 0.0)
    occluder = place_occluder(np.random.default_rng(seed), mask, depth)
    visible = np.count_nonzero(mask & ~occluder.mask) / mask.sum()
    assert 0.5 <= visible <= 0.7
    assert occluder.depth_mm == pytest.approx(depth[mask].min() - OCCLUDER_MARGIN_MM)
    assert occluder.rgb.shape == (48, 64, 3)
    assert occluder.rgb[occluder.mask].std() > 0.0


def test_occluder_gives_up_on_a_one_pixel_object():
    mask = np.zeros((48, 64), bool)
    mask[20, 30] = True
    with pytest.raises(RuntimeError, match="could not hide"):
        place_occluder(np.random.default_rng(0), mask, np.full((48, 64), 400.0))


def test_occluder_rejects_bad_inputs():
    mask = _disk_mask()
    with pytest.raises(ValueError, match="non-empty"):
        place_occluder(np.random.default_rng(0), np.zeros_like(mask), np.zeros(mask.shape))
    with pytest.raises(ValueError, match="must match"):
        place_occluder(np.random.default_rng(0), mask, np.zeros((4, 4)))
    with pytest.raises(ValueError, match="visible_range"):
        place_occluder(np.random.default_rng(0), mask, np.zeros(mask.shape), (0.8, 0.6))
