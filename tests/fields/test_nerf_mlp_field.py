import pytest
import torch
import torch.nn.functional as F

from nerffeat_lite.fields import HarmonicEncoding, NerfMLPField, cube_lattice
from nerffeat_lite.rendering.volume import render_rays

SMALL = {"n_harmonics": 6, "width": 32}


def linear_shapes(module):
    return [
        (m.in_features, m.out_features) for m in module.modules() if isinstance(m, torch.nn.Linear)
    ]


def test_default_is_the_paper_architecture():
    field = NerfMLPField()
    assert linear_shapes(field.trunk) == [(360, 256), (256, 256)]
    assert linear_shapes(field.density_head) == [(256, 1)]
    assert linear_shapes(field.colour_head) == [(256 + 360, 256), (256, 3)]
    softplus = [m for m in field.modules() if isinstance(m, torch.nn.Softplus)]
    assert len(softplus) == 3 and all(m.beta == 10.0 for m in softplus)
    assert field.density_head.bias.item() == -1.5
    assert isinstance(field.colour_head[-1], torch.nn.Sigmoid)
    expected = HarmonicEncoding(60, omega0=0.1)(torch.tensor([[0.3, -0.2, 0.9]]))
    torch.testing.assert_close(field.position_encoding(torch.tensor([[0.3, -0.2, 0.9]])), expected)


@pytest.mark.parametrize("lead", [(), (5,), (3, 7), (2, 1, 4)])
def test_shapes_and_ranges_for_any_leading_shape(lead):
    torch.manual_seed(0)
    field = NerfMLPField(**SMALL, initial_silhouette=0.1)
    points = 2.4 * torch.rand(*lead, 3) - 1.2
    directions = F.normalize(torch.randn(*lead, 3), dim=-1)
    out = field(points, directions)
    assert out.density.shape == lead and out.colour.shape == (*lead, 3) and out.feature is None
    assert out.density.dtype == torch.float32
    assert (out.density >= 0).all()
    assert ((out.colour >= 0) & (out.colour <= 1)).all()
    torch.testing.assert_close(field.density(points), out.density)


def test_density_is_scaled_softplus_of_the_head():
    torch.manual_seed(1)
    field = NerfMLPField(**SMALL, density_scale=7.0)
    points = 2 * torch.rand(50, 3) - 1
    raw = field.density_head(field.trunk(field.position_encoding(points)))[:, 0]
    expected = 7.0 * torch.log1p(torch.exp(10.0 * raw)) / 10.0
    torch.testing.assert_close(field.density(points), expected)


def test_density_scale_reproduces_per_sample_opacity():
    """With intervals of length 1 / s, alpha = 1 - exp(-softplus_10(raw)) as in the public code."""
    torch.manual_seed(2)
    field = NerfMLPField(**SMALL, initial_silhouette=0.5)
    points = 2 * torch.rand(50, 3) - 1
    raw = field.density_head(field.trunk(field.position_encoding(points)))[:, 0]
    alpha = 1 - torch.exp(-field.density(points) * (1.0 / field.density_scale))
    torch.testing.assert_close(alpha, 1 - torch.exp(-F.softplus(raw, beta=10.0)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_initial_silhouette(cube_rays, seed):
    torch.manual_seed(seed)
    rays = cube_rays(128, 32, seed=seed)
    with torch.no_grad():
        public = NerfMLPField(**SMALL)
        fog = NerfMLPField(**SMALL, initial_silhouette=0.1)
        empty = render_rays(public, rays.origins, rays.directions, rays.samples).silhouette
        faint = render_rays(fog, rays.origins, rays.directions, rays.samples).silhouette
    assert empty.max() < 1e-3  # the public bias -1.5 starts (almost) empty
    assert ((faint > 0.05) & (faint < 0.3)).all()


def test_density_grid_is_the_density_on_the_lattice():
    torch.manual_seed(3)
    field = NerfMLPField(**SMALL)
    grid = field.density_grid(5, chunk_size=7)
    assert grid.shape == (5, 5, 5) and not grid.requires_grad
    expected = field.density(cube_lattice(5).reshape(-1, 3)).reshape(5, 5, 5).detach()
    torch.testing.assert_close(grid, expected)


def test_gradients_reach_every_parameter(cube_rays):
    torch.manual_seed(4)
    field = NerfMLPField(**SMALL, initial_silhouette=0.2)
    rays = cube_rays(32, 16)
    out = render_rays(field, rays.origins, rays.directions, rays.samples)
    (out.colour.sum() + out.silhouette.sum()).backward()
    for name, parameter in field.named_parameters():
        assert parameter.grad is not None and parameter.grad.abs().sum() > 0, name


def test_config_rebuilds_the_architecture():
    field = NerfMLPField(n_harmonics=3, width=8, trunk_layers=3, direction_harmonics=1)
    clone = NerfMLPField(**field.config())
    clone.load_state_dict(field.state_dict())
    points = 2 * torch.rand(10, 3) - 1
    directions = F.normalize(torch.randn(10, 3), dim=-1)
    torch.testing.assert_close(clone(points, directions).colour, field(points, directions).colour)


def test_bad_inputs_are_rejected():
    field = NerfMLPField(**SMALL)
    with pytest.raises(ValueError, match="points"):
        field(torch.zeros(4, 2), torch.zeros(4, 2))
    with pytest.raises(ValueError, match="directions"):
        field(torch.zeros(4, 3), torch.zeros(3))
    with pytest.raises(ValueError, match="float"):
        field.density(torch.zeros(4, 3, dtype=torch.float64))


@pytest.mark.parametrize(
    "kwargs",
    [{"width": 0}, {"trunk_layers": 0}, {"density_scale": -1.0}, {"initial_silhouette": 0.0}],
)
def test_bad_arguments_are_rejected(kwargs):
    with pytest.raises(ValueError):
        NerfMLPField(**{**SMALL, **kwargs})
