import numpy as np
import pytest
import torch

from nerffeat_lite.inference.matching import best_matches


@pytest.mark.parametrize("count, block_rows", [(0, 32), (1, 32), (33, 32), (100, 7), (64, 1)])
def test_blocked_matches_equal_the_whole_matrix_argmax(count, block_rows):
    generator = torch.Generator().manual_seed(count)
    queries = torch.randn(count, 12, generator=generator)
    keys = torch.randn(500, 12, generator=generator)
    scores, index = best_matches(queries, keys.T.contiguous(), block_rows)
    similarity = queries @ keys.T  # written out whole, as an independent computation
    assert index.dtype == torch.int64 and index.shape == (count,)
    torch.testing.assert_close(index, similarity.argmax(dim=1), rtol=0, atol=0)
    torch.testing.assert_close(scores, similarity.max(dim=1).values)


def test_a_query_equal_to_a_key_matches_it_when_keys_have_unit_norm():
    keys = torch.nn.functional.normalize(
        torch.randn(50, 4, generator=torch.Generator().manual_seed(0)), dim=1
    )
    scores, index = best_matches(keys[[7, 3, 41]], keys.T.contiguous())
    np.testing.assert_array_equal(index.numpy(), [7, 3, 41])
    torch.testing.assert_close(scores, torch.ones(3))


def test_ties_go_to_the_lowest_index():
    keys_t = torch.ones(2, 5)
    _, index = best_matches(torch.ones(3, 2), keys_t)
    np.testing.assert_array_equal(index.numpy(), [0, 0, 0])


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="share F"):
        best_matches(torch.zeros(3, 12), torch.zeros(11, 40))
    with pytest.raises(ValueError, match="no keys"):
        best_matches(torch.zeros(3, 12), torch.zeros(12, 0))
    with pytest.raises(ValueError, match="block_rows"):
        best_matches(torch.zeros(3, 12), torch.zeros(12, 4), block_rows=0)
