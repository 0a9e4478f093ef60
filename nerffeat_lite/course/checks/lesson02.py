"""Checks of the exercises of ``02_stage1_nerf``: the pseudo-Huber loss, PSNR, the silhouette of a
ball of constant density and the silhouette loss of a toy mask.

Each check recomputes the answer independently (the closed form in numpy, scikit-image's PSNR,
the package's renderer on finely sampled rays) and raises ``AssertionError`` with a hint when the
learner's answer differs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from skimage.metrics import peak_signal_noise_ratio

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.fields.base import FieldOutput
from nerffeat_lite.rendering.sampling import stratified_samples
from nerffeat_lite.rendering.volume import render_rays

__all__ = [
    "TOY_BALL_RADIUS",
    "TOY_MASK_RADIUS",
    "TOY_SCALE",
    "check_best_density",
    "check_ball_silhouette",
    "check_pseudo_huber",
    "check_psnr",
    "toy_mask",
]

TOY_MASK_RADIUS = 0.5
"""Radius of the toy mask's disc (exercise 02.4)."""
TOY_BALL_RADIUS = 0.6
"""Radius of the toy ball of constant density, larger than the disc (exercise 02.4)."""
TOY_SCALE = 0.1
"""Pseudo-Huber scale of the toy silhouette loss (the series' ``huber_scale``)."""


def _numbers(value) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().double().numpy()
    return np.asarray(value, dtype=np.float64)


def _matches(got, expected, rtol: float = 1e-6) -> bool:
    got, expected = _numbers(got), _numbers(expected)
    return got.shape == expected.shape and bool(np.allclose(got, expected, rtol=rtol, atol=1e-12))


def _pseudo_huber(residual: np.ndarray, scale: float) -> float:
    return float(np.mean(scale**2 * (np.sqrt(1.0 + (residual / scale) ** 2) - 1.0)))


def check_pseudo_huber(pseudo_huber: Callable[[torch.Tensor, float], torch.Tensor]) -> None:
    """Exercise 02.1: the mean pseudo-Huber loss ``mean(delta^2 (sqrt(1 + (r / delta)^2) - 1))``.

    Args:
        pseudo_huber: the learner's function ``(residual tensor, scale delta) -> scalar tensor``,
            written with torch operations so that it can be backpropagated.
    """
    rng = np.random.default_rng(2)
    cases = [
        (rng.normal(0.0, 0.02, (64, 3)), 0.1),  # small residuals: the quadratic part
        (rng.normal(0.0, 1.0, (128,)), 0.1),  # large residuals: the linear part
        (rng.uniform(-3.0, 3.0, (7, 5)), 0.5),
    ]
    for residual, scale in cases:
        got = pseudo_huber(torch.as_tensor(residual), scale)
        if _numbers(got).size != 1:
            raise AssertionError("return one number: the mean over every entry of the residual")
        expected = _pseudo_huber(residual, scale)
        if not _matches(got, expected):
            if _matches(got, expected * residual.size):
                raise AssertionError("that is the sum over the entries; the series uses the mean")
            if _matches(got, np.mean(0.5 * residual**2)):
                raise AssertionError(
                    "that is half the squared error: true near 0 only; use the square root form"
                )
            if _matches(got, expected / scale**2):
                raise AssertionError("multiply by delta^2 so that the loss is r^2 / 2 near 0")
        assert_close(f"pseudo-Huber loss (scale {scale})", float(_numbers(got)), expected)
    residual = torch.tensor([0.05, -0.5, 2.0], dtype=torch.float64, requires_grad=True)
    loss = pseudo_huber(residual, 0.1)
    if not isinstance(loss, torch.Tensor) or not loss.requires_grad:
        raise AssertionError("write the loss with torch operations so that it has a gradient")
    (gradient,) = torch.autograd.grad(loss, residual)
    expected_gradient = residual / torch.sqrt(1.0 + (residual / 0.1) ** 2) / residual.numel()
    assert_close("gradient of the loss", gradient, expected_gradient.detach())
    passed(
        "02.1",
        "matches the closed form; the gradient per entry is r / sqrt(1 + (r / delta)^2), "
        "never larger than delta",
    )


def check_psnr(psnr: Callable[[torch.Tensor, torch.Tensor], float]) -> None:
    """Exercise 02.2: PSNR in dB of an image against its target, values in [0, 1].

    Args:
        psnr: the learner's function ``(rendered (H, W, 3), target (H, W, 3)) -> float``.
    """
    rng = np.random.default_rng(3)
    for noise in (0.01, 0.05, 0.2):
        target = rng.uniform(0.0, 1.0, (16, 12, 3))
        rendered = np.clip(target + rng.normal(0.0, noise, target.shape), 0.0, 1.0)
        got = float(_numbers(psnr(torch.as_tensor(rendered), torch.as_tensor(target))))
        expected = peak_signal_noise_ratio(target, rendered, data_range=1.0)
        mse = np.mean((rendered - target) ** 2)
        if not np.isclose(got, expected, atol=1e-6):
            if np.isclose(got, -expected, atol=1e-6):
                raise AssertionError("the sign: PSNR = -10 log10(MSE) is positive for MSE < 1")
            if np.isclose(got, 2.0 * expected, atol=1e-6):
                raise AssertionError("10 log10 of the MSE, or 20 log10 of its square root")
            if np.isclose(got, -10.0 * np.log10(3.0 * mse), atol=1e-6):
                raise AssertionError("average the squared error over the channels too")
        assert_close(f"PSNR at noise {noise}", got, expected, atol=1e-6, rtol=0.0)
    passed("02.2", "matches scikit-image's peak_signal_noise_ratio with data_range=1")


def toy_mask(size: int = 33) -> tuple[torch.Tensor, torch.Tensor]:
    """The toy of exercises 02.3 and 02.4: one ray per pixel of a ``size x size`` grid over
    ``[-1, 1]^2``, each running along z.

    Returns:
        ``offsets (size, size)``: each ray's distance from the z axis, float64; ``mask (size,
        size)``: 1.0 where the offset is at most `TOY_MASK_RADIUS`, else 0.0.
    """
    axis = torch.linspace(-1.0, 1.0, size, dtype=torch.float64)
    y, x = torch.meshgrid(axis, axis, indexing="ij")
    offsets = torch.sqrt(x**2 + y**2)
    return offsets, (offsets <= TOY_MASK_RADIUS).double()


class _Ball:
    """Constant density ``sigma`` inside a ball at the origin, zero outside."""

    def __init__(self, radius: float, sigma: float) -> None:
        self.radius, self.sigma = radius, sigma

    def __call__(self, points: torch.Tensor, directions: torch.Tensor) -> FieldOutput:
        inside = points.norm(dim=-1) <= self.radius
        density = inside.to(points.dtype) * self.sigma
        return FieldOutput(density=density, colour=torch.ones_like(points))


def _rendered_ball_silhouette(offsets: torch.Tensor, radius: float, sigma: float) -> torch.Tensor:
    """Silhouettes of rays along z at ``offsets`` from the axis, by the package's renderer."""
    flat = offsets.reshape(-1).to(torch.float64)
    origins = torch.stack([flat, torch.zeros_like(flat), torch.full_like(flat, -2.0)], dim=-1)
    directions = torch.zeros_like(origins)
    directions[:, 2] = 1.0
    near, far = torch.zeros_like(flat), torch.full_like(flat, 4.0)
    samples = stratified_samples(near, far, 4096, jitter=False)
    out = render_rays(_Ball(radius, sigma), origins, directions, samples)
    return out.silhouette.reshape(offsets.shape)


def check_ball_silhouette(
    ball_silhouette: Callable[[torch.Tensor, float, float], torch.Tensor],
) -> None:
    """Exercise 02.3: the silhouette ``S = 1 - exp(-sigma L)`` of rays through a ball.

    Args:
        ball_silhouette: the learner's function ``(offsets, radius, sigma) -> silhouettes`` for
            rays at distance ``offsets`` from the ball's centre, same shape as ``offsets``.
    """
    offsets = torch.tensor([0.0, 0.2, 0.45, 0.59, 0.61, 0.9], dtype=torch.float64)
    for radius, sigma in ((0.6, 3.0), (0.3, 10.0)):
        got = ball_silhouette(offsets, radius, sigma)
        expected = _rendered_ball_silhouette(offsets, radius, sigma)
        values = _numbers(got)
        if values.shape == expected.shape and np.isnan(values).any():
            raise AssertionError(
                "NaN for rays that miss the ball: clamp radius^2 - offset^2 at 0 before the root"
            )
        half_chord = np.sqrt(np.clip(radius**2 - offsets.numpy() ** 2, 0.0, None))
        if _matches(got, 1.0 - np.exp(-sigma * half_chord), rtol=1e-9):
            raise AssertionError("a ray crosses the whole chord: twice sqrt(radius^2 - offset^2)")
        assert_close(
            f"silhouettes (radius {radius}, sigma {sigma})", got, expected, atol=5e-3, rtol=0.0
        )
    passed("02.3", "matches the package's renderer on 4096 samples per ray")


def _toy_losses(sigmas: np.ndarray) -> np.ndarray:
    offsets, mask = (t.numpy() for t in toy_mask())
    chord = 2.0 * np.sqrt(np.clip(TOY_BALL_RADIUS**2 - offsets**2, 0.0, None))
    return np.array(
        [_pseudo_huber(1.0 - np.exp(-sigma * chord) - mask, TOY_SCALE) for sigma in sigmas]
    )


def check_best_density(sigmas: Sequence[float], losses: Sequence[float], best_sigma: float) -> None:
    """Exercise 02.4: the silhouette loss of the toy ball against the toy mask, per density.

    Args:
        sigmas: the densities tried.
        losses: the learner's mean pseudo-Huber silhouette loss (scale `TOY_SCALE`) for each.
        best_sigma: the density of the smallest loss.
    """
    sigmas = _numbers(sigmas).reshape(-1)
    expected = _toy_losses(sigmas)
    got = _numbers(losses).reshape(-1)
    if got.shape == expected.shape and not np.allclose(got, expected, rtol=1e-5, atol=1e-9):
        offsets, mask = (t.numpy() for t in toy_mask())
        chord = 2.0 * np.sqrt(np.clip(TOY_BALL_RADIUS**2 - offsets**2, 0.0, None))
        inverted = np.array(
            [_pseudo_huber(np.exp(-sigma * chord) - mask, TOY_SCALE) for sigma in sigmas]
        )
        if np.allclose(got, inverted, rtol=1e-5):
            raise AssertionError("the silhouette is 1 - exp(-sigma L), not the transmittance")
    assert_close("silhouette losses", got, expected, rtol=1e-5, atol=1e-9)
    best = float(sigmas[np.argmin(expected)])
    chosen = np.flatnonzero(np.isclose(sigmas, float(best_sigma), rtol=1e-9, atol=0.0))
    # Near-ties may round either way: any density whose loss is the smallest to 1e-6 counts.
    if chosen.size == 0 or expected[chosen[0]] > expected.min() * (1.0 + 1e-6):
        raise AssertionError(
            f"best_sigma {best_sigma}: pick the density of the smallest loss, one of `sigmas`"
        )
    passed(
        "02.4",
        f"the loss is smallest at sigma = {best:.3g}: denser fills the ring outside the mask, "
        "thinner leaves the disc translucent",
    )
