import numpy as np
import pytest

from nerffeat_lite.inference.mask_head import head_mask, largest_component


def test_largest_component_keeps_only_the_biggest_blob():
    mask = np.zeros((10, 10), dtype=bool)
    mask[1:3, 1:3] = True  # 4 pixels
    mask[5:9, 4:9] = True  # 20 pixels
    kept = largest_component(mask)
    assert kept.sum() == 20 and kept[5:9, 4:9].all()
    assert not largest_component(np.zeros((4, 4), dtype=bool)).any()


def test_diagonal_neighbours_are_one_component():
    mask = np.eye(5, dtype=bool)
    mask[0, 4] = True  # a lone pixel, 8-connected to nothing
    np.testing.assert_array_equal(largest_component(mask), np.eye(5, dtype=bool))


def test_head_mask_is_the_largest_component_of_the_positive_logits():
    logits = np.full((8, 8), -3.0, dtype=np.float32)
    logits[1:5, 1:5] = 2.0  # the object, 16 pixels
    logits[6, 6] = 5.0  # a confident blob of one pixel
    logits[0, 7] = 0.0  # zero is not positive
    expected = np.zeros((8, 8), dtype=bool)
    expected[1:5, 1:5] = True
    np.testing.assert_array_equal(head_mask(logits), expected)


def test_largest_component_rejects_a_batch():
    with pytest.raises(ValueError, match="shape"):
        largest_component(np.zeros((2, 4, 4), dtype=bool))
