import math

import pytest
import torch

from nerffeat_lite.fields import ConstantBox, SoftSphere
from nerffeat_lite.geometry.cameras import camera_rays
from nerffeat_lite.rendering.images import render_image
from nerffeat_lite.rendering.sampling import RaySamples, ray_box_intersection, stratified_samples
from nerffeat_lite.rendering.volume import compositing_weights, quantile_depth, render_rays

SIGMA, HALF = 1.7, 0.5  # slab density and half-thickness


def slab_rays(n_samples, jitter, dtype=torch.float64):
    """Rays through a constant-density box at several angles; the box is the sampling volume."""
    field = ConstantBox(SIGMA, [-HALF] * 3, [HALF] * 3)
    angles = torch.linspace(0.0, 0.12, 5, dtype=dtype)  # the last ones exit through a side
    directions = torch.stack([torch.sin(angles), torch.zeros_like(angles), torch.cos(angles)], -1)
    directions = directions * 3.0  # non-unit length on purpose
    origins = torch.tensor([[0.0, 0.0, -4.0]], dtype=dtype).expand_as(directions)
    near, far, hit = ray_box_intersection(
        origins, directions, field.box_min.to(dtype), field.box_max.to(dtype)
    )
    assert hit.all()
    samples = stratified_samples(
        near, far, n_samples, jitter=jitter, generator=torch.Generator().manual_seed(0)
    )
    length = (far - near) * directions.norm(dim=-1)  # world length inside the slab
    return field, origins, directions, samples, near, length


@pytest.mark.parametrize("jitter", [False, True])
def test_slab_silhouette_is_one_minus_exp_sigma_length(jitter):
    field, origins, directions, samples, _, length = slab_rays(32, jitter)
    out = render_rays(field, origins, directions, samples)
    expected = 1.0 - torch.exp(-SIGMA * length)
    torch.testing.assert_close(out.weights.sum(-1), expected, rtol=0, atol=1e-12)
    torch.testing.assert_close(out.silhouette, expected, rtol=0, atol=1e-12)


def test_slab_expected_depth_matches_closed_form():
    field, origins, directions, samples, near, length = slab_rays(4096, jitter=False)
    out = render_rays(field, origins, directions, samples)
    norms = directions.norm(dim=-1)
    # In world length: entry e0 + 1/sigma - L e / (1 - e), e = exp(-sigma L); back to parameters.
    e = torch.exp(-SIGMA * length)
    world = 1 / SIGMA - length * e / (1 - e)
    torch.testing.assert_close(out.depth, near + world / norms, rtol=0, atol=1e-5)


@pytest.mark.parametrize("quantile", [0.2, 0.5, 0.9])
def test_slab_depth_quantile_matches_closed_form(quantile):
    field, origins, directions, samples, near, length = slab_rays(4096, jitter=False)
    out = render_rays(field, origins, directions, samples)
    norms = directions.norm(dim=-1)
    # (1 - exp(-sigma u)) / (1 - exp(-sigma L)) = q at world length u into the slab.
    world = -torch.log(1 - quantile * (1 - torch.exp(-SIGMA * length))) / SIGMA
    depth = quantile_depth(out.weights, out.samples, out.silhouette, quantile)
    torch.testing.assert_close(depth, near + world / norms, rtol=0, atol=1e-5)


def test_depth_quantile_interpolates_within_the_interval_it_falls_in():
    # Two unit intervals [1, 2] and [2, 3] with weights 0.1 and 0.3 (silhouette 0.4, so 25 % and
    # 75 % once normalised), then an empty ray.
    starts = torch.tensor([[1.0, 2.0], [1.0, 2.0]])
    samples = RaySamples(starts=starts, ends=starts + 1.0, points=starts + 0.5)
    weights = torch.tensor([[0.1, 0.3], [0.0, 0.0]])
    silhouette = weights.sum(-1)
    for quantile, expected in [(0.125, 1.5), (0.25, 2.0), (0.5, 2 + 1 / 3), (0.875, 2.5 + 1 / 3)]:
        depth = quantile_depth(weights, samples, silhouette, quantile)
        torch.testing.assert_close(depth, torch.tensor([expected, 0.0]))
    with pytest.raises(ValueError, match="quantile"):
        quantile_depth(weights, samples, silhouette, 1.0)
    with pytest.raises(ValueError, match="weights"):
        quantile_depth(weights[:, :1], samples, silhouette, 0.5)


def test_colour_and_feature_are_weight_blends():
    field, origins, directions, samples, _, length = slab_rays(64, jitter=True)
    background = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    out = render_rays(field, origins, directions, samples, background=background)
    s = 1.0 - torch.exp(-SIGMA * length)
    expected = s[:, None] * field.colour.double() + (1 - s)[:, None] * background
    torch.testing.assert_close(out.colour, expected, rtol=0, atol=1e-6)
    # Feature = blended position: equals sum w x, computed independently here.
    points = origins[:, None] + samples.points[..., None] * directions[:, None]
    torch.testing.assert_close(out.feature, (out.weights[..., None] * points).sum(1))


def test_weights_by_hand_for_two_samples():
    weights, transmittance = compositing_weights(torch.tensor([2.0, 1.0]), torch.tensor([0.5, 1.0]))
    T1 = math.exp(-1.0)
    assert weights.tolist() == pytest.approx([1 - T1, T1 * (1 - math.exp(-1.0))])
    assert transmittance.tolist() == pytest.approx([1.0, T1, math.exp(-2.0)])


def test_render_image_sphere_silhouette_matches_projected_disc():
    # Camera at distance d = 3, sphere radius r = 0.6: the disc radius is f r / sqrt(d^2 - r^2).
    f, size = 80.0, 64
    K = torch.tensor(
        [[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1]], dtype=torch.float64
    )
    pose = torch.eye(4, dtype=torch.float64)
    pose[2, 3] = 3.0
    image = render_image(
        SoftSphere(radius=0.6, softness=1e-4, sigma_max=1e4),  # practically opaque
        K,
        pose,
        size,
        size,
        [-1.0] * 3,
        [1.0] * 3,
        n_samples=128,
    )
    radius_px = f * 0.6 / math.sqrt(3.0**2 - 0.6**2)
    area = (image.silhouette > 0.5).sum().item()
    assert area == pytest.approx(math.pi * radius_px**2, rel=0.02)
    centre = image.depth[size // 2, size // 2].item()
    assert centre == pytest.approx(3.0 - 0.6, abs=2.0 / 128)  # one sampling bin
    assert image.feature.shape == (size, size, 3)


def test_render_image_depth_quantile_is_that_of_its_rays():
    K = torch.tensor([[20.0, 0, 3.5], [0, 20.0, 3.5], [0, 0, 1]], dtype=torch.float64)
    pose = torch.eye(4, dtype=torch.float64)
    pose[2, 3] = 3.0
    sphere, box = SoftSphere(radius=0.6, softness=0.05), ([-1.0] * 3, [1.0] * 3)
    image = render_image(sphere, K, pose, 8, 8, *box, n_samples=64, depth_quantile=0.3)
    # The same rays rendered by hand: pixel (u, v) = (3, 5).
    origins, directions = camera_rays(K[None], pose[None], torch.tensor([[[3.0, 5.0]]]).double())
    near, far, _ = ray_box_intersection(origins[0], directions[0], *map(torch.tensor, box))
    samples = stratified_samples(near, far, 64, jitter=False)
    out = render_rays(sphere, origins[0], directions[0], samples)
    expected = quantile_depth(out.weights, out.samples, out.silhouette, 0.3)
    torch.testing.assert_close(image.depth[5, 3], expected[0])
    assert image.depth[5, 3] < out.depth[0]  # a soft surface: its 30 % point is in front
    with pytest.raises(ValueError, match="depth_quantile"):
        render_image(sphere, K, pose, 8, 8, *box, depth_quantile=0.0)


def test_rays_missing_the_box_render_background_and_zero_silhouette():
    K = torch.tensor([[10.0, 0, 0], [0, 10.0, 0], [0, 0, 1]])
    pose = torch.eye(4)
    pose[:3, 3] = torch.tensor([50.0, 0.0, 3.0])  # box far to the side of the camera's view
    image = render_image(
        SoftSphere(), K, pose, 4, 4, [-1.0] * 3, [1.0] * 3, background=torch.tensor([1.0, 0.5, 0.0])
    )
    assert image.silhouette.abs().max() == 0
    torch.testing.assert_close(image.colour[0, 0], torch.tensor([1.0, 0.5, 0.0]))


def test_render_is_device_and_dtype_agnostic_float32():
    field, origins, directions, samples, _, length = slab_rays(
        32, jitter=False, dtype=torch.float32
    )
    out = render_rays(field, origins, directions, samples)
    assert out.colour.dtype == torch.float32
    torch.testing.assert_close(out.silhouette, (1 - torch.exp(-SIGMA * length)).float())


def test_rays_from_camera_match_box_geometry():
    # A ray through the principal point hits the slab at depth 4 - 0.5.
    K = torch.tensor([[[50.0, 0, 10], [0, 50.0, 10], [0, 0, 1]]])
    pose = torch.eye(4)[None]
    pose[0, 2, 3] = 4.0
    o, d = camera_rays(K, pose, torch.tensor([[[10.0, 10.0]]]))
    near, far, _ = ray_box_intersection(o[0], d[0], torch.full((3,), -HALF), torch.full((3,), HALF))
    assert near.item() == pytest.approx(3.5) and far.item() == pytest.approx(4.5)
