import math

import numpy as np
import pytest
import torch

from nerffeat_lite.course.checks import lesson01
from nerffeat_lite.fields import ConstantBox, SoftSphere
from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import render_rays


@pytest.fixture
def rays():
    field = SoftSphere(radius=0.6, sigma_max=2.0, softness=0.05)
    origins = torch.tensor([[0.0, 0.0, -3.0]]).repeat(3, 1).double()
    directions = torch.tensor([[0.0, 0.0, 1.0], [0.1, 0.05, 1.0], [-0.15, 0.1, 1.0]]).double()
    near, far, _ = ray_box_intersection(origins, directions, -torch.ones(3), torch.ones(3))
    samples = stratified_samples(near, far, 32, jitter=False)
    background = torch.ones(3, dtype=torch.float64)
    return field, origins, directions, samples, background


def _composite(field, origins, directions, samples, background, unit_lengths=False):
    points = origins[:, None] + samples.points[..., None] * directions[:, None]
    output = field(points, torch.nn.functional.normalize(directions, dim=-1)[:, None])
    norms = torch.ones(len(origins), 1) if unit_lengths else directions.norm(dim=-1, keepdim=True)
    alpha = 1 - torch.exp(-output.density * samples.lengths * norms)
    ones = torch.ones_like(alpha[:, :1])
    weights = torch.cumprod(torch.cat([ones, 1 - alpha], -1), -1)[:, :-1] * alpha
    silhouette = weights.sum(-1)
    depth = (weights * samples.points).sum(-1) / silhouette
    colour = (weights[..., None] * output.colour).sum(-2) + (1 - silhouette)[:, None] * background
    return silhouette, depth, colour


def test_composite_passes_for_weights_made_with_cumprod(rays, capsys):
    lesson01.check_composite(*rays, *_composite(*rays))
    assert "Exercise 01.1 passed" in capsys.readouterr().out


def test_composite_names_unit_lengths_unnormalised_depth_and_missing_background(rays):
    field, origins, directions, samples, background = rays
    silhouette, depth, colour = _composite(*rays)
    unit = _composite(*rays, unit_lengths=True)
    with pytest.raises(AssertionError, match="z-normalised"):
        lesson01.check_composite(*rays, *unit)
    with pytest.raises(AssertionError, match="divide it by S"):
        lesson01.check_composite(*rays, silhouette, depth * silhouette, colour)
    bare = colour - (1 - silhouette)[:, None] * background
    with pytest.raises(AssertionError, match="background"):
        lesson01.check_composite(*rays, silhouette, depth, bare)


def test_quantile_depth_passes_in_closed_form(capsys):
    def closed(sigma, s0, length, q):
        return s0 - math.log(1 - q * (1 - math.exp(-sigma * length))) / sigma

    lesson01.check_quantile_depth(closed)
    assert "Exercise 01.2 passed" in capsys.readouterr().out


def test_quantile_depth_of_an_infinite_slab_or_the_mean_fails():
    with pytest.raises(AssertionError, match="infinitely deep"):
        lesson01.check_quantile_depth(lambda sigma, s0, length, q: s0 - math.log(1 - q) / sigma)

    def mean_depth(sigma, s0, length, q):
        silhouette = 1 - math.exp(-sigma * length)
        return s0 + 1 / sigma - length * math.exp(-sigma * length) / silhouette

    with pytest.raises(AssertionError, match="instead of"):
        lesson01.check_quantile_depth(mean_depth)


def test_sample_count_errors_match_the_renderer_and_pass(capsys):
    counts = [8, 16, 32, 64]
    slab = ConstantBox(2.0, [-1.0, -1.0, -0.4], [1.0, 1.0, 0.7])
    origin = torch.tensor([[0.0, 0.0, -3.0]], dtype=torch.float64)
    direction = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64)
    near, far, _ = ray_box_intersection(origin, direction, -torch.ones(3), torch.ones(3))
    errors = []
    for n in counts:
        out = render_rays(slab, origin, direction, stratified_samples(near, far, n, jitter=False))
        errors.append(abs(out.silhouette.item() - (1 - math.exp(-2.0 * 1.1))))
    lesson01.check_sample_count_errors(counts, errors)
    assert "Exercise 01.3 passed" in capsys.readouterr().out


def test_sample_count_errors_that_are_signed_or_made_up_fail():
    counts = [8, 16, 32, 64]
    expected = lesson01.slab_sample_errors(counts)
    signs = np.where(np.arange(len(counts)) % 2 == 0, 1.0, -1.0)
    with pytest.raises(AssertionError, match="absolute"):
        lesson01.check_sample_count_errors(counts, expected * signs)
    with pytest.raises(AssertionError, match="differs"):
        lesson01.check_sample_count_errors(counts, 1.0 / np.asarray(counts))
