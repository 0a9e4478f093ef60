import math

import pytest
import torch

from nerffeat_lite.stage2.mask_loss import mask_loss, soft_dice_loss


def test_soft_dice_matches_a_hand_computed_case():
    # p = sigmoid(0) = 0.5 on both pixels, mask (1, 0): overlap 0.5, sum p + sum m = 2,
    # so 1 - (2 * 0.5 + 1) / (2 + 1) = 1/3.
    logits = torch.zeros(1, 1, 2)
    masks = torch.tensor([[[True, False]]])
    assert soft_dice_loss(logits, masks).item() == pytest.approx(1 / 3)


def test_soft_dice_averages_over_the_batch_and_goes_to_0_and_1():
    masks = torch.zeros(2, 4, 4, dtype=torch.bool)
    masks[:, 1:3, 1:3] = True
    right = torch.where(masks, 30.0, -30.0)
    assert soft_dice_loss(right, masks).item() == pytest.approx(0.0, abs=1e-6)
    # Everything wrong: overlap ~0, total 4 + 12 = 16 -> 1 - 1/17.
    assert soft_dice_loss(-right, masks).item() == pytest.approx(1 - 1 / 17, abs=1e-6)
    mixed = torch.stack([right[0], -right[1]])
    assert soft_dice_loss(mixed, masks).item() == pytest.approx((1 - 1 / 17) / 2, abs=1e-6)


def test_mask_loss_is_bce_plus_weighted_dice():
    torch.manual_seed(0)
    logits = torch.randn(3, 5, 6)
    masks = torch.rand(3, 5, 6) > 0.5
    p = torch.sigmoid(logits).double()
    m = masks.double()
    bce = -(m * torch.log(p) + (1 - m) * torch.log(1 - p)).mean().item()
    dice = (1 - (2 * (p * m).sum((1, 2)) + 1) / (p.sum((1, 2)) + m.sum((1, 2)) + 1)).mean().item()
    assert mask_loss(logits, masks, 0.0).item() == pytest.approx(bce, rel=1e-5)
    assert mask_loss(logits, masks, 2.5).item() == pytest.approx(bce + 2.5 * dice, rel=1e-5)
    assert math.isfinite(mask_loss(logits, torch.zeros_like(masks), 1.0).item())


def test_shapes_are_checked():
    with pytest.raises(ValueError, match="logits and masks"):
        soft_dice_loss(torch.zeros(2, 4, 4), torch.zeros(2, 4, 5))
    with pytest.raises(ValueError, match="logits and masks"):
        soft_dice_loss(torch.zeros(4, 4), torch.zeros(4, 4))
