import numpy as np
import pytest
import torch

from nerffeat_lite.course.checks import lesson00
from nerffeat_lite.geometry.poses import relative_to_anchor


def _pose(rng, distance=400.0):
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = rng.normal(scale=30.0, size=3) + [0.0, 0.0, distance]
    return pose


@pytest.fixture
def scene():
    rng = np.random.default_rng(0)
    points = rng.uniform(-50.0, 50.0, size=(40, 3))
    K = np.array([[200.0, 0.0, 80.0], [0.0, 210.0, 60.0], [0.0, 0.0, 1.0]])
    return points, K, _pose(rng)


def test_projection_passes_with_k_r_t_and_the_division_by_depth(scene, capsys):
    points, K, pose = scene
    camera = points @ pose[:3, :3].T + pose[:3, 3]
    pixels = (camera @ K.T)[:, :2] / camera[:, 2:]
    lesson00.check_projection(points, K, pose, pixels)
    assert "Exercise 00.1 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    "mistake, hint",
    [("no_division", "divide"), ("object_frame", "camera"), ("transposed_K", "differs")],
)
def test_projection_names_the_mistake(scene, mistake, hint):
    points, K, pose = scene
    camera = points @ pose[:3, :3].T + pose[:3, 3]
    if mistake == "no_division":
        pixels = (camera @ K.T)[:, :2]
    elif mistake == "object_frame":
        pixels = (points @ K.T)[:, :2] / (points @ K.T)[:, 2:]
    else:
        pixels = (camera @ K)[:, :2] / (camera @ K)[:, 2:]
    with pytest.raises(AssertionError, match=hint):
        lesson00.check_projection(points, K, pose, pixels)


@pytest.fixture
def poses():
    rng = np.random.default_rng(1)
    return np.stack([_pose(rng) for _ in range(5)]), _pose(rng)


def test_relative_poses_pass_as_t_i_times_the_inverse_anchor(poses, capsys):
    absolute, anchor = poses
    lesson00.check_relative_poses(absolute, anchor, absolute @ np.linalg.inv(anchor))
    assert "Exercise 00.2 passed" in capsys.readouterr().out


def test_relative_poses_accept_the_package_tensors(poses):
    absolute, anchor = poses
    relative, _ = relative_to_anchor(torch.from_numpy(np.concatenate([anchor[None], absolute])))
    lesson00.check_relative_poses(torch.from_numpy(absolute), anchor, relative[1:])


@pytest.mark.parametrize(
    "wrong, hint",
    [
        (lambda a, t0: np.linalg.inv(t0) @ a, "reversed"),
        (lambda a, t0: a @ t0, "inverse"),
        (lambda a, t0: a, "differs"),
    ],
)
def test_relative_poses_name_the_mistake(poses, wrong, hint):
    absolute, anchor = poses
    with pytest.raises(AssertionError, match=hint):
        lesson00.check_relative_poses(absolute, anchor, wrong(absolute, anchor))


@pytest.fixture
def off_centre_points():
    rng = np.random.default_rng(2)
    return rng.uniform(0.0, 1.0, size=(300, 3)) * [90.0, 40.0, 20.0] + [5.0, -3.0, 7.0]


def test_diameter_passes_as_the_largest_pairwise_distance(off_centre_points, capsys):
    points = off_centre_points
    largest = np.sqrt(((points[:, None] - points[None]) ** 2).sum(-1)).max()
    lesson00.check_diameter(points, largest)
    assert "Exercise 00.3 passed" in capsys.readouterr().out


@pytest.mark.parametrize(
    "wrong, hint",
    [
        (lambda p: np.linalg.norm(p.max(0) - p.min(0)), "bounding box"),
        (lambda p: 2 * np.linalg.norm(p, axis=1).max(), "origin"),
        (lambda p: np.linalg.norm(p, axis=1).max(), "differs"),
    ],
)
def test_diameter_names_the_mistake(off_centre_points, wrong, hint):
    with pytest.raises(AssertionError, match=hint):
        lesson00.check_diameter(off_centre_points, wrong(off_centre_points))
