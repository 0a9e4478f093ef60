"""Pinhole cameras in the OpenCV convention: rays through pixel centres and projection.

Conventions (as BOP): x right, y down, z forward; pixel centres at integer coordinates, so pixel
(u, v) = (column, row) sees the direction ``K^-1 [u, v, 1]``; ``P = K [R | t]`` with poses as 4x4
object-to-camera matrices. Distances are in whatever unit the poses use (mm in BOP files,
normalised units inside the fields).
"""

from __future__ import annotations

import torch

__all__ = ["camera_rays", "check_intrinsics", "invert_pose", "pixel_grid", "project_points"]


def check_intrinsics(K: torch.Tensor) -> None:
    """Raise ``ValueError`` unless ``K`` is a finite, invertible batch of 3x3 matrices.

    Args:
        K: intrinsics, shape ``(B, 3, 3)``.
    """
    if K.ndim != 3 or K.shape[-2:] != (3, 3):
        raise ValueError(f"K must have shape (B, 3, 3), got {tuple(K.shape)}")
    if not torch.isfinite(K).all():
        raise ValueError("K contains non-finite values")
    if (torch.linalg.det(K.double()).abs() < 1e-12).any():
        raise ValueError("K is singular")


def _check_poses(poses: torch.Tensor, name: str) -> None:
    if poses.ndim != 3 or poses.shape[-2:] != (4, 4):
        raise ValueError(f"{name} must have shape (B, 4, 4), got {tuple(poses.shape)}")


def pixel_grid(height: int, width: int, device=None, dtype=None) -> torch.Tensor:
    """All pixel centres of an image, row-major.

    Args:
        height: image height H in pixels.
        width: image width W in pixels.
        device: tensor device.
        dtype: floating dtype (torch's default if None).

    Returns:
        ``(H * W, 2)`` tensor of ``(u, v)`` = (column, row) integer pixel centres.

    Example:
        >>> pixel_grid(2, 3)[:4].tolist()
        [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]
    """
    if height <= 0 or width <= 0:
        raise ValueError(f"image size must be positive, got {height}x{width}")
    v, u = torch.meshgrid(
        torch.arange(height, device=device, dtype=dtype),
        torch.arange(width, device=device, dtype=dtype),
        indexing="ij",
    )
    return torch.stack([u.reshape(-1), v.reshape(-1)], dim=-1)


def invert_pose(poses: torch.Tensor) -> torch.Tensor:
    """Invert rigid 4x4 transforms exactly, using ``R^T`` rather than a general inverse.

    Args:
        poses: ``(B, 4, 4)`` rigid transforms ``[R | t]``.

    Returns:
        ``(B, 4, 4)`` transforms ``[R^T | -R^T t]``.
    """
    _check_poses(poses, "poses")
    R_t = poses[:, :3, :3].transpose(1, 2)
    inverse = torch.zeros_like(poses)
    inverse[:, :3, :3] = R_t
    inverse[:, :3, 3] = -(R_t @ poses[:, :3, 3:4]).squeeze(-1)
    inverse[:, 3, 3] = 1.0
    return inverse


def camera_rays(
    K: torch.Tensor, world_to_camera: torch.Tensor, pixels: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rays through pixel centres, in the world (object or NeRF) frame.

    The direction of pixel ``(u, v)`` is ``R^T K^-1 [u, v, 1]``: it is *z-normalised*, i.e. its
    camera-frame z component is 1, so the ray parameter ``s`` of the point ``o + s d`` equals that
    point's camera depth ``z``. Rendered expected depths are then directly comparable to depth
    images (which store z, not distance along the ray).

    Args:
        K: intrinsics, ``(B, 3, 3)``.
        world_to_camera: poses mapping world points to camera points, ``(B, 4, 4)``
            (BOP ``cam_R_m2c``, ``cam_t_m2c`` for the object frame).
        pixels: pixel coordinates ``(B, N, 2)`` as ``(u, v)``, integer at pixel centres.

    Returns:
        ``origins (B, N, 3)`` (the camera centre, repeated) and ``directions (B, N, 3)``
        (z-normalised, not unit length), both in world units and frame.

    Example:
        >>> K = torch.tensor([[[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]]])
        >>> o, d = camera_rays(K, torch.eye(4)[None], torch.tensor([[[32.0, 24.0]]]))
        >>> d.tolist()
        [[[0.0, 0.0, 1.0]]]
    """
    check_intrinsics(K)
    _check_poses(world_to_camera, "world_to_camera")
    if pixels.ndim != 3 or pixels.shape[-1] != 2 or pixels.shape[0] != K.shape[0]:
        raise ValueError(
            f"pixels must have shape (B={K.shape[0]}, N, 2), got {tuple(pixels.shape)}"
        )
    pixels = pixels.to(K.dtype)
    homogeneous = torch.cat([pixels, torch.ones_like(pixels[..., :1])], dim=-1)  # (B, N, 3)
    directions_cam = homogeneous @ torch.linalg.inv(K).transpose(1, 2)  # z == 1
    camera_to_world = invert_pose(world_to_camera)
    rotation = camera_to_world[:, :3, :3]
    directions = directions_cam @ rotation.transpose(1, 2)
    origins = camera_to_world[:, None, :3, 3].expand_as(directions)
    return origins, directions


def project_points(
    K: torch.Tensor, world_to_camera: torch.Tensor, points: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project world points to pixels, ``p ~ K (R x + t)``.

    Args:
        K: ``(B, 3, 3)`` intrinsics.
        world_to_camera: ``(B, 4, 4)`` poses.
        points: ``(B, N, 3)`` world points.

    Returns:
        ``pixels (B, N, 2)`` as ``(u, v)`` and camera depths ``z (B, N)``.
    """
    check_intrinsics(K)
    _check_poses(world_to_camera, "world_to_camera")
    if points.ndim != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (B, N, 3), got {tuple(points.shape)}")
    camera_points = (
        points @ world_to_camera[:, :3, :3].transpose(1, 2) + world_to_camera[:, None, :3, 3]
    )
    z = camera_points[..., 2]
    image = camera_points @ K.transpose(1, 2)
    return image[..., :2] / image[..., 2:3], z
