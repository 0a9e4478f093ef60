import cv2
import numpy as np
import pytest

from data_synth.views import intrinsics, look_at, sample_pose

WIDTH, HEIGHT = 160, 120
RADIUS, DIAMETER = 60.0, 110.0


def _poses(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    K = intrinsics(WIDTH, HEIGHT)
    return [sample_pose(rng, K, WIDTH, HEIGHT, RADIUS, DIAMETER) for _ in range(n)]


def test_intrinsics_focal_and_off_centre_principal_point():
    K = intrinsics(WIDTH, HEIGHT)
    assert K[0, 0] == K[1, 1] == pytest.approx(1.4 * WIDTH)
    assert K[0, 1] == 0 and np.array_equal(K[2], [0, 0, 1])
    centre = np.array([(WIDTH - 1) / 2, (HEIGHT - 1) / 2])
    offset = np.abs(K[:2, 2] - centre)
    assert np.all(offset > 0.5) and np.all(offset < 0.05 * WIDTH)


def test_look_at_points_the_optical_axis_at_the_origin_with_y_down():
    centre = np.array([300.0, -200.0, 250.0])
    rotation = look_at(centre)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation @ -centre, [0, 0, np.linalg.norm(centre)], atol=1e-9)
    # The object's up (+z) points up in the image, i.e. along -y of the camera.
    assert (rotation @ [0, 0, 1])[1] < 0


def test_poses_are_rigid_and_keep_elevation_and_distance_ranges():
    K = intrinsics(WIDTH, HEIGHT)
    for pose in _poses(200):
        rotation, translation = pose[:3, :3], pose[:3, 3]
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
        np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])
        camera_centre = -rotation.T @ translation
        distance = np.linalg.norm(camera_centre)
        elevation = np.degrees(np.arcsin(camera_centre[2] / distance))
        assert 10.0 - 1e-9 <= elevation <= 80.0 + 1e-9
        coverage = K[1, 1] * DIAMETER / (distance * HEIGHT)
        assert 0.35 - 1e-9 <= coverage <= 0.6 + 1e-9


def test_bounding_sphere_projects_inside_the_image():
    K = intrinsics(WIDTH, HEIGHT)
    directions = np.random.default_rng(1).normal(size=(4000, 3))
    sphere = RADIUS * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    for pose in _poses(100):
        rvec, _ = cv2.Rodrigues(pose[:3, :3])
        pixels, _ = cv2.projectPoints(sphere, rvec, pose[:3, 3], K, None)
        pixels = pixels.reshape(-1, 2)
        assert pixels.min() >= -0.5
        assert pixels[:, 0].max() <= WIDTH - 0.5 and pixels[:, 1].max() <= HEIGHT - 0.5


def test_origin_is_placed_off_centre_and_roll_covers_all_angles():
    K = intrinsics(WIDTH, HEIGHT)
    poses = _poses(200)
    origins = np.array([K @ pose[:3, 3] for pose in poses])
    origins = origins[:, :2] / origins[:, 2:]
    offsets = np.linalg.norm(origins - K[:2, 2], axis=1)
    assert np.median(offsets) > 10.0
    assert np.ptp(origins[:, 0]) > 0.4 * WIDTH and np.ptp(origins[:, 1]) > 0.3 * HEIGHT
    # Image direction of the object's up axis: the in-plane roll spreads it over all angles.
    ups = np.array([pose[:2, 2] for pose in poses])
    angles = np.arctan2(ups[:, 1], ups[:, 0])
    histogram, _ = np.histogram(angles, bins=8, range=(-np.pi, np.pi))
    assert np.all(histogram > 5)


def test_same_generator_state_gives_same_pose_and_seeds_differ():
    np.testing.assert_array_equal(_poses(3, seed=5)[2], _poses(3, seed=5)[2])
    assert not np.allclose(_poses(1, seed=5)[0], _poses(1, seed=6)[0])


def test_impossible_framing_raises():
    K = intrinsics(WIDTH, HEIGHT)
    with pytest.raises(RuntimeError, match="no pose keeps"):
        sample_pose(
            np.random.default_rng(0), K, WIDTH, HEIGHT, 60.0, 120.0, (0.99, 0.99), max_tries=50
        )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"diameter_mm": 130.0}, "diameter_mm"),
        ({"coverage": (0.7, 0.5)}, "coverage"),
        ({"elevation_deg": (10.0, 95.0)}, "elevation_deg"),
    ],
)
def test_bad_sampling_ranges_are_rejected(kwargs, message):
    K = intrinsics(WIDTH, HEIGHT)
    arguments = {"radius_mm": RADIUS, "diameter_mm": DIAMETER} | kwargs
    with pytest.raises(ValueError, match=message):
        sample_pose(np.random.default_rng(0), K, WIDTH, HEIGHT, **arguments)
