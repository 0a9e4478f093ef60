"""Weak labels: camera poses relative to an anchor frame, and the transfer back to the object frame.

NeRF-Feat never sees the object frame while training. It gets each training image's pose relative
to the first training frame (the *anchor*), ``T_rel_i = T_i T_0^-1``: these map points of the anchor
camera frame (the NeRF's world frame) into camera ``i``. A pose estimated in the NeRF frame,
``T_est`` (NeRF frame to camera), becomes an object pose through the anchor's own label ``T_0``:
``T_m2c = T_est T_0``, because an object point ``x`` sits at ``T_0 x`` in the anchor frame.
"""

from __future__ import annotations

import torch

from nerffeat_lite.geometry.cameras import invert_pose

__all__ = ["object_pose_from_anchor", "relative_to_anchor"]


def relative_to_anchor(
    object_to_camera: torch.Tensor, anchor_index: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Split absolute poses into weak labels: poses relative to one anchor frame, plus its pose.

    Args:
        object_to_camera: ``(B, 4, 4)`` absolute poses ``T_i`` (object to camera i).
        anchor_index: which frame is the anchor (the paper uses the first training frame).

    Returns:
        ``relative (B, 4, 4)`` with ``relative[i] = T_i T_anchor^-1`` (``relative[anchor]`` is the
        identity) and ``anchor (4, 4)`` = ``T_anchor``.
    """
    if object_to_camera.ndim != 3 or object_to_camera.shape[-2:] != (4, 4):
        raise ValueError(f"poses must have shape (B, 4, 4), got {tuple(object_to_camera.shape)}")
    if not 0 <= anchor_index < object_to_camera.shape[0]:
        raise ValueError(f"anchor_index {anchor_index} outside 0..{object_to_camera.shape[0] - 1}")
    anchor = object_to_camera[anchor_index]
    relative = object_to_camera @ invert_pose(anchor[None])
    return relative, anchor


def object_pose_from_anchor(nerf_to_camera: torch.Tensor, anchor: torch.Tensor) -> torch.Tensor:
    """Map poses estimated in the NeRF (anchor camera) frame into the dataset's object frame.

    Args:
        nerf_to_camera: ``(B, 4, 4)`` estimated poses, NeRF frame to camera.
        anchor: ``(4, 4)`` the anchor frame's object-to-camera pose ``T_0``.

    Returns:
        ``(B, 4, 4)`` object-to-camera poses ``T_est T_0``.
    """
    if anchor.shape != (4, 4):
        raise ValueError(f"anchor must have shape (4, 4), got {tuple(anchor.shape)}")
    return nerf_to_camera @ anchor
