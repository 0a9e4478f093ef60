import numpy as np
import pytest
import torch

from nerffeat_lite.course.checks import lesson02
from nerffeat_lite.stage1.train import pseudo_huber


def test_pseudo_huber_check_accepts_the_package_loss(capsys):
    lesson02.check_pseudo_huber(pseudo_huber)
    assert "Exercise 02.1 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("wrong", "hint"),
    [
        (lambda r, d: (d**2 * (torch.sqrt(1 + (r / d) ** 2) - 1)).sum(), "sum"),
        (lambda r, d: (0.5 * r**2).mean(), "squared"),
        (lambda r, d: (torch.sqrt(1 + (r / d) ** 2) - 1).mean(), "delta\\^2"),
        (lambda r, d: r.abs().mean(), "pseudo-Huber loss"),
    ],
)
def test_pseudo_huber_check_rejects_wrong_losses(wrong, hint):
    with pytest.raises(AssertionError, match=hint):
        lesson02.check_pseudo_huber(wrong)


def test_pseudo_huber_check_wants_a_gradient():
    def without_gradient(r, d):
        value = np.mean(d**2 * (np.sqrt(1 + (r.detach().numpy() / d) ** 2) - 1))
        return torch.tensor(value)

    with pytest.raises(AssertionError, match="gradient"):
        lesson02.check_pseudo_huber(without_gradient)


def _psnr(rendered, target):
    return float(-10 * torch.log10((rendered - target).pow(2).mean()))


def test_psnr_check_accepts_the_definition(capsys):
    lesson02.check_psnr(_psnr)
    assert "Exercise 02.2 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("wrong", "hint"),
    [
        (lambda a, b: -_psnr(a, b), "sign"),
        (lambda a, b: 2 * _psnr(a, b), "20 log10"),
        (lambda a, b: float(-10 * torch.log10((a - b).pow(2).sum(-1).mean())), "channels"),
    ],
)
def test_psnr_check_rejects_wrong_formulas(wrong, hint):
    with pytest.raises(AssertionError, match=hint):
        lesson02.check_psnr(wrong)


def _ball(offsets, radius, sigma):
    chord = 2 * torch.sqrt((radius**2 - offsets**2).clamp_min(0))
    return 1 - torch.exp(-sigma * chord)


def test_ball_silhouette_check_accepts_the_closed_form(capsys):
    lesson02.check_ball_silhouette(_ball)
    assert "Exercise 02.3 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("wrong", "hint"),
    [
        (lambda o, r, s: 1 - torch.exp(-s * torch.sqrt((r**2 - o**2).clamp_min(0))), "chord"),
        (lambda o, r, s: 1 - torch.exp(-s * 2 * torch.sqrt(r**2 - o**2)), "NaN"),
        (lambda o, r, s: torch.exp(-s * 2 * torch.sqrt((r**2 - o**2).clamp_min(0))), "silhouettes"),
    ],
)
def test_ball_silhouette_check_rejects_wrong_answers(wrong, hint):
    with pytest.raises(AssertionError, match=hint):
        lesson02.check_ball_silhouette(wrong)


def _toy_losses(sigmas, silhouette=_ball):
    offsets, mask = lesson02.toy_mask()
    return [
        float(pseudo_huber(silhouette(offsets, lesson02.TOY_BALL_RADIUS, s) - mask, 0.1))
        for s in sigmas
    ]


def test_best_density_check_accepts_the_sweep(capsys):
    sigmas = np.geomspace(0.5, 50, 41)
    losses = _toy_losses(sigmas)
    lesson02.check_best_density(sigmas, losses, sigmas[int(np.argmin(losses))])
    assert "Exercise 02.4 passed" in capsys.readouterr().out


def test_best_density_check_rejects_a_wrong_sweep_or_choice():
    sigmas = np.geomspace(0.5, 50, 41)
    losses = _toy_losses(sigmas)
    with pytest.raises(AssertionError, match="best_sigma"):
        lesson02.check_best_density(sigmas, losses, sigmas[-1])
    inverted = _toy_losses(sigmas, lambda o, r, s: 1 - _ball(o, r, s))
    with pytest.raises(AssertionError, match="transmittance"):
        lesson02.check_best_density(sigmas, inverted, sigmas[0])
    squared = [float(((_ball(*lesson02.toy_mask()[:1], 0.6, s) - 1) ** 2).mean()) for s in sigmas]
    with pytest.raises(AssertionError, match="silhouette losses"):
        lesson02.check_best_density(sigmas, squared, sigmas[0])


def test_toy_mask_is_a_disc():
    offsets, mask = lesson02.toy_mask(5)
    assert offsets.shape == mask.shape == (5, 5)
    assert mask[2, 2] == 1 and mask[0, 0] == 0
    assert torch.equal(mask, (offsets <= lesson02.TOY_MASK_RADIUS).double())
