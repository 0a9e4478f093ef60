import cv2
import numpy as np
import torch

from nerffeat_lite.geometry.poses import object_pose_from_anchor, relative_to_anchor


def random_poses(n, seed):
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    for T in poses:
        T[:3, :3] = cv2.Rodrigues(rng.normal(size=3))[0]
        T[:3, 3] = rng.normal(size=3) * 50 + [0, 0, 500]
    return torch.tensor(poses)


def test_relative_poses_are_identity_at_anchor_and_map_anchor_frame_points():
    poses = random_poses(5, 0)
    relative, anchor = relative_to_anchor(poses, anchor_index=2)
    np.testing.assert_allclose(relative[2].numpy(), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(anchor.numpy(), poses[2].numpy())
    x = torch.tensor([10.0, -20.0, 5.0, 1.0], dtype=torch.float64)
    in_anchor = poses[2] @ x
    for i in range(5):
        np.testing.assert_allclose((relative[i] @ in_anchor).numpy(), (poses[i] @ x).numpy())


def test_anchor_transfer_recovers_absolute_poses_exactly():
    poses = random_poses(6, 1)
    relative, anchor = relative_to_anchor(poses)
    np.testing.assert_allclose(
        object_pose_from_anchor(relative, anchor).numpy(), poses.numpy(), atol=1e-10
    )
