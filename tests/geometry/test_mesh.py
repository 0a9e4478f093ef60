"""Marching cubes on analytic grids (radius, index order, world mapping) and Chamfer distances."""

import numpy as np
import pytest
import torch
import trimesh

from nerffeat_lite.geometry.bounds import Bounds
from nerffeat_lite.geometry.mesh import chamfer_distance, extract_mesh, sample_surface

RESOLUTION = 41
VOXEL = 2.0 / (RESOLUTION - 1)


def blob(centre, radius, resolution=RESOLUTION):
    """Density ``radius - |x - centre|`` on the face-inclusive lattice: positive inside a ball."""
    axis = np.linspace(-1.0, 1.0, resolution)
    points = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    return radius - np.linalg.norm(points - np.asarray(centre), axis=-1)


def test_sphere_vertices_sit_at_radius_half_within_a_voxel():
    mesh = extract_mesh(torch.tensor(blob([0, 0, 0], 0.5)), level=0.0)
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert np.abs(radii - 0.5).max() < VOXEL
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.5**3, rel=0.03)
    outward = np.einsum("ij,ij->i", mesh.face_normals, mesh.triangles_center)
    assert (outward > 0).all()


def test_lattice_includes_the_faces_exactly():
    # Marching cubes interpolates linearly, so a linear density puts every vertex on its plane.
    axis = np.linspace(-1.0, 1.0, 9)
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    for coordinate, axis_index in ((x, 0), (y, 1), (z, 2)):
        plane = extract_mesh(coordinate, level=0.3)
        np.testing.assert_allclose(plane.vertices[:, axis_index], 0.3, atol=1e-6)  # float32
        others = np.delete(plane.vertices, axis_index, axis=1)
        assert others.min() == -1.0 and others.max() == 1.0


def test_index_order_is_x_y_z_and_bounds_map_to_the_world():
    centre = np.array([0.5, -0.25, 0.1])
    mesh = extract_mesh(blob(centre, 0.2), level=0.0)
    np.testing.assert_allclose(mesh.vertices.mean(axis=0), centre, atol=VOXEL / 4)
    bounds = Bounds(centre=[100.0, 0.0, -50.0], half_extent=[20.0, 20.0, 20.0], scale=25.0)
    world = extract_mesh(blob(centre, 0.2), level=0.0, bounds=bounds)
    np.testing.assert_allclose(world.vertices, bounds.from_normalised(mesh.vertices))
    np.testing.assert_allclose(world.vertices.mean(axis=0), [112.5, -6.25, -47.5], atol=0.2)


def test_largest_component_drops_the_smaller_blob():
    grid = np.maximum(blob([-0.4, 0, 0], 0.3), blob([0.5, 0.5, 0.5], 0.15))
    both = extract_mesh(grid, level=0.0)
    assert len(both.split(only_watertight=False)) == 2
    largest = extract_mesh(grid, level=0.0, largest_component=True)
    np.testing.assert_allclose(largest.vertices.mean(axis=0), [-0.4, 0, 0], atol=VOXEL / 4)
    assert np.linalg.norm(largest.vertices - [-0.4, 0, 0], axis=1).max() < 0.3 + VOXEL


def test_chamfer_hand_computed_cases():
    line = np.array([[10.0 * i, 0.0, 0.0] for i in range(5)])
    shifted = line + [0.0, 3.0, 4.0]  # every nearest neighbour is the shifted twin, 5 away
    result = chamfer_distance(line, shifted, threshold=1.0)
    assert result["a_to_b"] == pytest.approx(5.0)
    assert result["b_to_a"] == pytest.approx(5.0)
    assert result["mean"] == pytest.approx(5.0)
    assert result["f_score"] == 0.0

    result = chamfer_distance([[0, 0, 0], [10, 0, 0]], [[0, 0, 0]], threshold=1.0)
    assert (result["a_to_b"], result["b_to_a"], result["mean"]) == (5.0, 0.0, 2.5)
    assert (result["precision"], result["recall"]) == (0.5, 1.0)
    assert result["f_score"] == pytest.approx(2 / 3)


def test_chamfer_of_a_mesh_to_itself_is_zero_and_to_a_shifted_copy_the_shift():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=50.0)
    same = chamfer_distance(mesh.vertices, mesh.vertices)
    assert same["mean"] == 0.0 and same["f_score"] == 1.0
    assert same["threshold"] == pytest.approx(0.01 * np.sqrt(3) * 100.0, rel=1e-3)
    a, b = sample_surface(mesh, 4000, seed=0), sample_surface(mesh, 4000, seed=1)
    spacing = np.sqrt(mesh.area / 4000)  # typical distance between neighbouring samples
    assert chamfer_distance(a, b)["mean"] < 0.7 * spacing
    np.testing.assert_array_equal(sample_surface(mesh, 10, seed=3), sample_surface(mesh, 10, 3))
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    far = chamfer_distance(box.vertices, box.vertices + [0.0, 0.0, 7.0])
    # Top corners are 6 from the other box's bottom corners, bottom corners 7: both ways 6.5.
    assert (far["a_to_b"], far["b_to_a"]) == (6.5, 6.5)


def test_bad_inputs_raise_value_errors():
    with pytest.raises(ValueError, match="shape"):
        extract_mesh(np.zeros((4, 4)), level=0.5)
    with pytest.raises(ValueError, match="strictly between"):
        extract_mesh(blob([0, 0, 0], 0.5), level=5.0)
    with pytest.raises(ValueError, match="non-finite"):
        extract_mesh(np.full((4, 4, 4), np.nan), level=0.0)
    with pytest.raises(ValueError, match="b_points"):
        chamfer_distance(np.zeros((3, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="threshold"):
        chamfer_distance(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="n must be"):
        sample_surface(trimesh.creation.box(), 0, seed=0)
