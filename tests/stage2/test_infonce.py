import math

import pytest
import torch
import torch.nn.functional as F

from nerffeat_lite.stage2.infonce import info_nce


def test_equals_an_explicit_cross_entropy_over_positive_and_negatives():
    generator = torch.Generator().manual_seed(0)
    q = torch.randn(3, 5, 4, generator=generator)
    g = torch.randn(3, 5, 4, generator=generator)
    z = torch.randn(3, 7, 4, generator=generator)
    expected = []
    for b in range(3):
        for i in range(5):
            logits = torch.cat([(q[b, i] @ g[b, i])[None], z[b] @ q[b, i]])
            expected.append(F.cross_entropy(logits[None], torch.tensor([0])))
    torch.testing.assert_close(info_nce(q, g, z), torch.stack(expected).mean())


def test_shared_negatives_equal_the_same_negatives_repeated_per_image():
    q, g, z = torch.randn(2, 4, 3), torch.randn(2, 4, 3), torch.randn(6, 3)
    torch.testing.assert_close(info_nce(q, g, z), info_nce(q, g, z.expand(2, -1, -1)))


def test_equal_logits_give_log_of_the_number_of_candidates():
    q = torch.zeros(1, 4, 3)
    assert float(info_nce(q, torch.randn(1, 4, 3), torch.randn(9, 3))) == pytest.approx(
        math.log(10)
    )


def test_minimum_is_reached_when_positives_match_and_negatives_differ():
    directions = torch.eye(4)
    q = 5.0 * directions[None]  # four pixels, orthogonal features
    matched = info_nce(q, q.clone(), -q[0])
    shuffled = info_nce(q, q[:, [1, 2, 3, 0]], -q[0])
    assert float(matched) < 1e-6 < float(shuffled)
    # Scaling matching features up drives the loss towards 0 from above.
    assert float(info_nce(2 * q, 2 * q, -2 * q[0])) <= float(matched)


def test_weights_select_pixels():
    q, g, z = torch.randn(1, 3, 2), torch.randn(1, 3, 2), torch.randn(5, 2)
    weights = torch.tensor([[1.0, 0.0, 1.0]])
    torch.testing.assert_close(info_nce(q, g, z, weights), info_nce(q[:, [0, 2]], g[:, [0, 2]], z))


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="queries"):
        info_nce(torch.zeros(2, 3), torch.zeros(2, 3), torch.zeros(4, 3))
    with pytest.raises(ValueError, match="negatives"):
        info_nce(torch.zeros(1, 2, 3), torch.zeros(1, 2, 3), torch.zeros(4, 2))
