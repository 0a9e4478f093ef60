import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from nerffeat_lite.fields import GridField, cube_lattice
from nerffeat_lite.rendering.volume import render_rays


def random_field(resolution=6, channels=3, seed=0, scale=2.0):
    torch.manual_seed(seed)
    field = GridField(resolution=resolution, appearance_channels=channels, head_width=8)
    with torch.no_grad():
        field.grid.normal_(0.0, scale)
    return field


def numpy_trilinear(grid, points):
    """Independent trilinear blend of ``grid (K, R, R, R)`` stored [k, z, y, x] at (P, 3) points."""
    resolution = grid.shape[-1]
    u = (points + 1.0) * (resolution - 1) / 2.0  # continuous lattice index per axis (x, y, z)
    base = np.clip(np.floor(u).astype(int), 0, resolution - 2)
    t = u - base
    out = np.zeros((points.shape[0], grid.shape[0]))
    for a in (0, 1):
        for b in (0, 1):
            for c in (0, 1):
                weight = (
                    (t[:, 0] if a else 1 - t[:, 0])
                    * (t[:, 1] if b else 1 - t[:, 1])
                    * (t[:, 2] if c else 1 - t[:, 2])
                )
                corner = grid[:, base[:, 2] + c, base[:, 1] + b, base[:, 0] + a]  # (K, P)
                out += weight[:, None] * corner.T
    return out


@pytest.mark.parametrize("lead", [(), (7,), (2, 5), (2, 3, 4)])
def test_shapes_and_ranges_for_any_leading_shape(lead):
    field = random_field()
    points = 2.4 * torch.rand(*lead, 3) - 1.2  # some outside the cube
    directions = F.normalize(torch.randn(*lead, 3), dim=-1)
    out = field(points, directions)
    assert out.density.shape == lead and out.colour.shape == (*lead, 3) and out.feature is None
    assert out.density.dtype == torch.float32
    assert (out.density >= 0).all()
    assert ((out.colour >= 0) & (out.colour <= 1)).all()


def test_interpolation_is_the_trilinear_blend():
    field = random_field(resolution=5, channels=2)
    points = np.random.default_rng(1).uniform(-1.0, 1.0, size=(500, 3))
    points[:4] = [[-1, -1, -1], [1, 1, 1], [1, -1, 0.3], [0, 0, 0]]  # corners, faces, centre
    got = field.interpolate(torch.tensor(points, dtype=torch.float32)).detach().numpy()
    expected = numpy_trilinear(field.grid.permute(3, 0, 1, 2).detach().double().numpy(), points)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)


def test_density_is_the_shifted_softplus_of_the_blend():
    field = random_field()
    points = 2 * torch.rand(100, 3) - 1
    raw = field.interpolate(points)[:, 0]
    expected = field.density_scale * torch.log1p(torch.exp(raw + field.density_shift))
    torch.testing.assert_close(field.density(points), expected)
    out = field(points, F.normalize(torch.randn(100, 3), dim=-1))
    torch.testing.assert_close(out.density, expected)


def test_density_grid_at_own_resolution_is_the_activated_grid_in_xyz_order():
    field = random_field()
    expected = field.density_scale * F.softplus(field.grid[..., 0] + field.density_shift)
    got = field.density_grid()
    assert got.shape == (6, 6, 6)
    torch.testing.assert_close(got, expected.permute(2, 1, 0).detach(), atol=1e-5, rtol=1e-5)


def test_density_grid_first_index_runs_along_x():
    field = GridField(resolution=4, appearance_channels=1)
    with torch.no_grad():
        field.grid[..., 0] = torch.arange(4.0)  # grows with the x index (the grid is [z, y, x])
    densities = field.density_grid(7)
    assert (densities.diff(dim=0) > 0).all()
    torch.testing.assert_close(densities.diff(dim=1), torch.zeros(7, 6, 7))
    torch.testing.assert_close(densities.diff(dim=2), torch.zeros(7, 7, 6))


def test_points_outside_the_cube_have_zero_density():
    field = random_field()
    inside = 0.999 * (2 * torch.rand(200, 3) - 1)
    outside = inside.clone()
    axis = torch.randint(0, 3, (200,))
    outside[torch.arange(200), axis] = torch.sign(inside[torch.arange(200), axis]) * 1.001
    assert (field.density(inside) > 0).all()
    assert (field.density(outside) == 0).all()


def test_initial_silhouette_matches_the_uniform_fog(cube_rays):
    field = GridField(resolution=16, initial_silhouette=0.1)
    rays = cube_rays(64, 32)
    out = render_rays(field, rays.origins, rays.directions, rays.samples)
    # Uniform density sigma0 with 2 sigma0 = -ln(0.9): S = 1 - 0.9^(chord / 2) exactly.
    torch.testing.assert_close(out.silhouette, 1 - 0.9 ** (rays.chord / 2), atol=1e-5, rtol=0)
    assert ((out.silhouette > 0.05) & (out.silhouette < 0.3)).all()


def test_upsample_keeps_the_field_at_the_new_lattice_points():
    field = random_field(resolution=5)
    lattice = cube_lattice(9).reshape(-1, 3)
    directions = F.normalize(torch.randn_like(lattice), dim=-1)
    before = field(lattice, directions)
    field.upsample(9)
    after = field(lattice, directions)
    assert field.resolution == 9 and field.grid.shape == (9, 9, 9, 4)
    torch.testing.assert_close(after.density, before.density, atol=1e-4, rtol=1e-5)
    torch.testing.assert_close(after.colour, before.colour, atol=1e-5, rtol=0)
    assert field.grid.requires_grad and field.grid in list(field.parameters())


def test_upsample_keeps_a_linear_field_everywhere():
    field = GridField(resolution=3, appearance_channels=1)
    coords = cube_lattice(3)  # [ix, iy, iz] order; the grid is [z, y, x]
    with torch.no_grad():
        linear = 0.3 * coords[..., 0] - 0.7 * coords[..., 1] + 0.2 * coords[..., 2]
        field.grid[:] = linear.permute(2, 1, 0)[..., None]
    points = 2 * torch.rand(300, 3) - 1
    before = field.interpolate(points).detach()
    field.upsample(8)
    torch.testing.assert_close(field.interpolate(points).detach(), before, atol=1e-5, rtol=0)


def test_upsample_rejects_a_smaller_resolution():
    with pytest.raises(ValueError, match="new_resolution"):
        GridField(resolution=8).upsample(4)


def test_total_variation():
    field = GridField(resolution=5, appearance_channels=2)
    assert field.total_variation().item() == 0.0
    with torch.no_grad():
        field.grid[:] = 0.5 * torch.arange(5.0)[:, None]  # a ramp of step 0.5 along x, all channels
        field.grid[..., 1:] *= 2.0  # appearance steps 1.0
    assert field.total_variation("density").item() == pytest.approx(0.25 / 3)
    assert field.total_variation("appearance").item() == pytest.approx(1.0 / 3)
    assert field.total_variation().item() == pytest.approx((0.25 + 2 * 1.0) / 3 / 3)
    field.total_variation().backward()
    assert field.grid.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="part"):
        field.total_variation("colour")


def test_gradients_reach_every_parameter(cube_rays):
    field = random_field(scale=0.5)
    rays = cube_rays(32, 16)
    out = render_rays(field, rays.origins, rays.directions, rays.samples)
    (out.colour.sum() + out.silhouette.sum()).backward()
    for name, parameter in field.named_parameters():
        assert parameter.grad is not None and parameter.grad.abs().sum() > 0, name


def test_parameter_groups_cover_every_parameter_once():
    field = GridField(resolution=4)
    groups = field.parameter_groups(0.1, 3e-3)
    assert [g["lr"] for g in groups] == [0.1, 3e-3]
    ids = [id(p) for g in groups for p in g["params"]]
    assert sorted(ids) == sorted(id(p) for p in field.parameters())
    torch.optim.Adam(groups)


def test_config_rebuilds_the_architecture_after_upsampling():
    field = GridField(resolution=4, appearance_channels=5, head_width=7, direction_harmonics=0)
    field.upsample(6)
    clone = GridField(**field.config())
    clone.load_state_dict(field.state_dict())
    points = 2 * torch.rand(10, 3) - 1
    directions = F.normalize(torch.randn(10, 3), dim=-1)
    torch.testing.assert_close(clone(points, directions).colour, field(points, directions).colour)


def test_initial_density_shift_formula():
    field = GridField(resolution=4, density_scale=5.0, initial_silhouette=0.2)
    sigma0 = 5.0 * math.log1p(math.exp(field.density_shift))
    assert 1 - math.exp(-2 * sigma0) == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("points", "directions", "match"),
    [
        (torch.zeros(4, 2), torch.zeros(4, 2), "points"),
        (torch.zeros(4, 3), torch.zeros(5, 3), "directions"),
        (torch.zeros(4, 3, dtype=torch.float64), torch.zeros(4, 3, dtype=torch.float64), "float"),
    ],
)
def test_bad_inputs_are_rejected(points, directions, match):
    with pytest.raises(ValueError, match=match):
        GridField(resolution=4)(points, directions)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"resolution": 1},
        {"appearance_channels": 0},
        {"initial_silhouette": 1.0},
        {"density_scale": 0},
    ],
)
def test_bad_arguments_are_rejected(kwargs):
    with pytest.raises(ValueError):
        GridField(**kwargs)
