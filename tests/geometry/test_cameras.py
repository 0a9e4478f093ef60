import cv2
import numpy as np
import pytest
import torch

from nerffeat_lite.geometry.cameras import camera_rays, invert_pose, pixel_grid, project_points


def random_pose(rng: np.random.Generator) -> np.ndarray:
    rvec = rng.normal(size=3)
    R, _ = cv2.Rodrigues(rvec)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = rng.normal(size=3) * 20 + np.array([0.0, 0.0, 400.0])
    return T


# cv2.projectPoints ignores skew, so the reference K has none.
K_ODD = np.array([[212.5, 0.0, 81.3], [0.0, 208.1, 57.9], [0.0, 0.0, 1.0]])


def test_rays_land_on_their_pixels_through_cv2_project_points():
    rng = np.random.default_rng(0)
    T = random_pose(rng)
    pixels = torch.tensor(rng.uniform(0, 160, size=(1, 50, 2)), dtype=torch.float64)
    K = torch.tensor(K_ODD)[None]
    origins, directions = camera_rays(K, torch.tensor(T)[None], pixels)
    depths = torch.tensor(rng.uniform(100, 900, size=(1, 50, 1)))
    points = (origins + depths * directions)[0].numpy()
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    projected, _ = cv2.projectPoints(points, rvec, T[:3, 3], K_ODD, None)
    np.testing.assert_allclose(projected[:, 0], pixels[0].numpy(), atol=1e-4)
    # z-normalised directions: the ray parameter equals the camera depth.
    camera_z = points @ T[2, :3] + T[2, 3]
    np.testing.assert_allclose(camera_z, depths[0, :, 0].numpy(), rtol=1e-9)


def test_project_points_matches_cv2():
    rng = np.random.default_rng(1)
    T = random_pose(rng)
    points = rng.normal(size=(30, 3)) * 50
    pixels, z = project_points(
        torch.tensor(K_ODD)[None], torch.tensor(T)[None], torch.tensor(points)[None]
    )
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    expected, _ = cv2.projectPoints(points, rvec, T[:3, 3], K_ODD, None)
    np.testing.assert_allclose(pixels[0].numpy(), expected[:, 0], atol=1e-6)
    np.testing.assert_allclose(z[0].numpy(), points @ T[2, :3] + T[2, 3])


def test_principal_ray_is_optical_axis_and_origin_is_camera_centre():
    T = random_pose(np.random.default_rng(2))
    K = torch.tensor(K_ODD)[None]
    pixel = torch.tensor([[[K_ODD[0, 2], K_ODD[1, 2]]]])
    origins, directions = camera_rays(K, torch.tensor(T)[None], pixel)
    np.testing.assert_allclose(origins[0, 0].numpy(), -T[:3, :3].T @ T[:3, 3], atol=1e-9)
    np.testing.assert_allclose(directions[0, 0].numpy(), T[2, :3], atol=1e-9)


def test_invert_pose_is_exact_inverse():
    T = torch.tensor(random_pose(np.random.default_rng(3)))[None]
    np.testing.assert_allclose((invert_pose(T) @ T)[0].numpy(), np.eye(4), atol=1e-12)


def test_pixel_grid_is_row_major_integer_centres():
    grid = pixel_grid(2, 3)
    assert grid.shape == (6, 2)
    assert grid[4].tolist() == [1.0, 1.0]


@pytest.mark.parametrize(
    "K, message",
    [
        (torch.zeros(1, 3, 3), "singular"),
        (torch.full((1, 3, 3), float("nan")), "non-finite"),
        (torch.eye(3), "shape"),
    ],
)
def test_bad_intrinsics_are_rejected(K, message):
    with pytest.raises(ValueError, match=message):
        camera_rays(K, torch.eye(4)[None], torch.zeros(1, 1, 2))
