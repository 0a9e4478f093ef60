"""Bounds from masks and poses: a rendered dataset, a closed-form sphere, the frame maps, errors."""

from pathlib import Path

import numpy as np
import pytest
import torch

import nerffeat_lite.geometry.bounds as bounds_module
from data_synth import SynthConfig, generate_dataset
from data_synth.views import look_at
from nerffeat_lite.bop import BopDataset, load_mask, load_model_points
from nerffeat_lite.geometry.bounds import Bounds, carve_visual_hull, estimate_bounds, lattice_points
from nerffeat_lite.geometry.cameras import project_points
from nerffeat_lite.geometry.poses import relative_to_anchor

SYNTH = SynthConfig(
    objects=("gadget",), train_views=20, test_views=2, occluded_test_views=0, width=96, height=72
)


@pytest.fixture(scope="module")
def gadget_views(tmp_path_factory: pytest.TempPathFactory):
    """Train masks, K, poses relative to frame 0, and the mesh vertices in the anchor frame."""
    root = generate_dataset(tmp_path_factory.mktemp("synth") / "ds", SYNTH, progress=False)
    frames = BopDataset(root, "train").frames(obj_id=1)
    masks = np.stack([load_mask(frame.mask_visib_path) for frame in frames])
    K = np.stack([frame.K for frame in frames])
    relative, anchor = relative_to_anchor(torch.tensor(np.stack([f.T_m2c for f in frames])))
    anchor = anchor.numpy()
    vertices = load_model_points(Path(root), 1) @ anchor[:3, :3].T + anchor[:3, 3]
    return masks, K, relative.numpy(), vertices


def sphere_views(
    centre, radius, n_views=12, distance=150.0, size=(80, 64), focal=90.0, angles=None
):
    """Cameras on a horizontal circle around a sphere, looking at it; masks in closed form.

    The cameras sit at ``angles`` (radians; ``n_views`` evenly spaced ones by default). A pixel is
    inside the mask when its ray (through the pixel centre) passes within ``radius`` of the
    centre.
    """
    if angles is None:
        angles = np.arange(n_views) * 2 * np.pi / n_views
    width, height = size
    K = np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]])
    v, u = np.mgrid[:height, :width]
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    poses, masks = [], []
    for angle in angles:
        offset = distance * np.array([np.cos(angle), np.sin(angle), 0.0])
        pose = np.eye(4)
        pose[:3, :3] = look_at(offset)
        pose[:3, 3] = -pose[:3, :3] @ (centre + offset)
        centre_cam = pose[:3, :3] @ centre + pose[:3, 3]
        along = rays @ centre_cam
        miss = np.linalg.norm(centre_cam - along[..., None] * rays, axis=-1)
        masks.append((miss < radius) & (along > 0))
        poses.append(pose)
    return np.stack(masks), np.tile(K, (len(poses), 1, 1)), np.stack(poses)


def test_gadget_vertices_fall_inside_a_tight_normalised_cube(gadget_views):
    masks, K, poses, vertices = gadget_views
    bounds = estimate_bounds(masks, K, poses, resolution=48)
    normalised = bounds.to_normalised(vertices)
    assert np.abs(normalised).max() < 1.0
    box_centre = (vertices.max(axis=0) + vertices.min(axis=0)) / 2
    true_radius = np.linalg.norm(vertices - box_centre, axis=1).max()
    assert bounds.scale < 1.6 * true_radius
    low, high = bounds.normalised_box
    assert (normalised >= low).all() and (normalised <= high).all()
    assert bounds.hull_contains(torch.tensor(normalised)).all()
    assert bounds.hull.shape == (48, 48, 48)


def test_sphere_box_matches_the_closed_form_hull():
    centre, radius = np.array([12.0, -7.0, 40.0]), 30.0
    masks, K, poses = sphere_views(centre, radius)
    bounds = estimate_bounds(masks, K, poses, resolution=64)
    # The hull of 12 tangent cones at distance D bulges to r / sqrt(1 - (r / D)^2) = 1.0206 r
    # along x, y and z. Carving adds the 2 px dilation, pixel rounding, and a voxel each for the
    # voxel-size tolerance and the padding; the search cube has half side 1.5 sqrt(2) r (the
    # back-projected half-diagonal of the square mask box, times the safety factor).
    hull_extent = radius / np.sqrt(1 - (radius / 150.0) ** 2)
    pixel = 150.0 / 90.0
    voxel = 2 * 1.5 * np.sqrt(2) * radius / 64
    slack = (2.0 + 1.0) * pixel + 2 * voxel
    assert (bounds.half_extent > radius).all()
    assert (bounds.half_extent < hull_extent + slack).all()
    np.testing.assert_allclose(bounds.centre, centre, atol=pixel)
    assert bounds.scale == pytest.approx(1.1 * bounds.half_extent.max())
    surface = centre + radius * np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1], [0.6, 0.0, -0.8]])
    assert bounds.hull_contains(torch.tensor(bounds.to_normalised(surface))).all()
    far = torch.tensor([[0.0, 0.0, 0.99], [0.99, 0.99, 0.0], [2.0, 0.0, 0.0]])
    assert not bounds.hull_contains(far).any()


def test_carving_keeps_the_sphere_and_removes_the_corners():
    centre, radius = np.zeros(3), 30.0
    masks, K, poses = sphere_views(centre, radius)
    hull = carve_visual_hull(masks, K, poses, centre, 2 * radius, resolution=32, dilation_px=0.0)
    points = 2 * radius * lattice_points(32)
    distance = np.linalg.norm(points, axis=-1)
    assert hull[distance < radius].all()
    assert not hull[distance > 1.3 * radius].any()


def test_a_too_small_search_cube_is_grown_until_it_holds_the_hull(monkeypatch):
    centre, radius = np.array([5.0, 5.0, -5.0]), 30.0
    masks, K, poses = sphere_views(centre, radius)
    monkeypatch.setattr(bounds_module, "_coarse_sphere", lambda *views: (centre, 0.3 * radius))
    bounds = estimate_bounds(masks, K, poses, resolution=32)
    # Doubled twice to a half side of 1.8 r: 3.4 mm voxels, of which the box gains about two.
    assert (bounds.half_extent > radius).all()
    assert (bounds.half_extent < 1.25 * radius).all()


def test_views_from_one_direction_do_not_bound_the_object():
    masks, K, poses = sphere_views(np.zeros(3), 30.0, angles=np.radians([0.0, 1.0]))
    with pytest.raises(ValueError, match="do not bound the object"):
        estimate_bounds(masks, K, poses, resolution=16)


def test_normalised_frame_round_trip_and_pose_for_arrays_and_tensors():
    bounds = Bounds(centre=[10.0, -20.0, 300.0], half_extent=[40.0, 30.0, 20.0], scale=44.0)
    points = np.array([[10.0, -20.0, 300.0], [54.0, -20.0, 300.0]])
    np.testing.assert_allclose(bounds.to_normalised(points), [[0, 0, 0], [1, 0, 0]])
    np.testing.assert_allclose(bounds.from_normalised(bounds.to_normalised(points)), points)
    tensor = torch.tensor(points, dtype=torch.float32)
    assert bounds.to_normalised(tensor).dtype == torch.float32
    np.testing.assert_allclose(bounds.from_normalised(bounds.to_normalised(tensor)), points)

    _, K, poses = sphere_views(np.array([10.0, -20.0, 300.0]), 30.0, n_views=3)
    K, poses = torch.tensor(K), torch.tensor(poses)
    world = torch.tensor(points)[None].expand(3, -1, -1)
    pixels, z = project_points(K, poses, world)
    pixels_n, z_n = project_points(K, bounds.normalise_pose(poses), bounds.to_normalised(world))
    np.testing.assert_allclose(pixels_n, pixels, atol=1e-9)
    np.testing.assert_allclose(z_n, z / bounds.scale, atol=1e-12)
    np.testing.assert_allclose(
        bounds.normalise_pose(poses.numpy()), bounds.normalise_pose(poses), atol=1e-12
    )
    np.testing.assert_allclose(bounds.normalised_box[1], [40 / 44, 30 / 44, 20 / 44])


def test_dict_round_trip_keeps_box_and_hull():
    hull = np.zeros((4, 4, 4), dtype=bool)
    hull[1, 2, 3] = True
    bounds = Bounds([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], 6.6, hull)
    again = Bounds.from_dict(bounds.to_dict())
    np.testing.assert_array_equal(again.centre, bounds.centre)
    np.testing.assert_array_equal(again.half_extent, bounds.half_extent)
    assert again.scale == bounds.scale
    np.testing.assert_array_equal(again.hull, hull)
    assert Bounds.from_dict(Bounds([0, 0, 0], [1, 1, 1], 1.0).to_dict()).hull is None
    # Voxel [1, 2, 3] of a 4^3 lattice spans [-0.5, 0] x [0, 0.5] x [0.5, 1].
    inside = bounds.hull_contains(torch.tensor([[-0.25, 0.25, 0.75], [0.25, 0.25, 0.75]]))
    assert inside.tolist() == [True, False]


def test_bad_inputs_raise_value_errors():
    masks, K, poses = sphere_views(np.zeros(3), 30.0, n_views=4)
    with pytest.raises(ValueError, match="K must have shape"):
        estimate_bounds(masks, K[:3], poses)
    with pytest.raises(ValueError, match="world_to_camera must have shape"):
        estimate_bounds(masks, K, poses[:, :3])
    with pytest.raises(ValueError, match="bool"):
        estimate_bounds(masks.astype(np.uint8), K, poses)
    empty = masks.copy()
    empty[2] = False
    with pytest.raises(ValueError, match=r"masks \[2\] are empty"):
        estimate_bounds(empty, K, poses)
    with pytest.raises(ValueError, match="two views"):
        estimate_bounds(masks[:1], K[:1], poses[:1])
    with pytest.raises(ValueError, match="margin"):
        estimate_bounds(masks, K, poses, margin=0.9)
    with pytest.raises(ValueError, match="resolution"):
        estimate_bounds(masks, K, poses, resolution=1)
    with pytest.raises(ValueError, match="scale"):
        Bounds([0, 0, 0], [1, 2, 1], 1.5)
    with pytest.raises(ValueError, match="lacks keys"):
        Bounds.from_dict({"centre": [0, 0, 0]})
