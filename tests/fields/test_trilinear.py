import pytest
import torch
import torch.nn.functional as F

from nerffeat_lite.fields.trilinear import trilinear


def grid_sample_reference(lattice, points):
    volume = lattice.permute(3, 0, 1, 2)[None]  # (1, K, z, y, x)
    values = F.grid_sample(volume, points.reshape(1, 1, 1, -1, 3), align_corners=True)
    return values.reshape(lattice.shape[3], -1).T


def random_case(resolution=7, channels=4, count=3000, spread=1.3, seed=0):
    generator = torch.Generator().manual_seed(seed)
    grid = torch.randn(resolution, resolution, resolution, channels, generator=generator)
    points = spread * (2.0 * torch.rand(count, 3, generator=generator) - 1.0)  # some outside
    return grid, points


def test_values_equal_grid_sample_inside_and_outside_the_cube():
    grid, points = random_case()
    points[:6] = torch.tensor(
        [[-1, -1, -1], [1, 1, 1], [1, -1, 0.3], [0, 0, 0], [1.1, 0, 0], [-1.4, 0.2, 0.9]]
    )
    torch.testing.assert_close(trilinear(grid, points), grid_sample_reference(grid, points))


def test_a_lattice_point_reads_its_own_value():
    grid, _ = random_case(resolution=5, channels=2)
    # Lattice point (i, j, k) = (x, y, z) indices (1, 3, 4) sits at -1 + 2 i / 4 per axis.
    point = torch.tensor([[-0.5, 0.5, 1.0]])
    torch.testing.assert_close(trilinear(grid, point)[0], grid[4, 3, 1])


def test_grid_gradient_equals_grid_sample_gradient():
    grid, points = random_case()
    upstream = torch.randn(points.shape[0], grid.shape[3])
    ours = grid.clone().requires_grad_()
    (trilinear(ours, points) * upstream).sum().backward()
    reference = grid.clone().requires_grad_()
    (grid_sample_reference(reference, points) * upstream).sum().backward()
    torch.testing.assert_close(ours.grad, reference.grad)


def test_points_that_need_a_gradient_get_grid_sample_gradients():
    grid, points = random_case(spread=0.9)
    ours = points.clone().requires_grad_()
    trilinear(grid, ours).square().sum().backward()
    reference = points.clone().requires_grad_()
    grid_sample_reference(grid, reference).square().sum().backward()
    torch.testing.assert_close(ours.grad, reference.grad)


@pytest.mark.parametrize(
    ("grid_shape", "points_shape"),
    [((1, 4, 4, 4, 3), (5, 3)), ((4, 4, 5, 3), (5, 3)), ((4, 4, 4, 3), (5, 2))],
)
def test_bad_shapes_are_refused(grid_shape, points_shape):
    with pytest.raises(ValueError, match="must have shape"):
        trilinear(torch.zeros(grid_shape), torch.zeros(points_shape))
