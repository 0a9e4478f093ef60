"""Checks of the exercises of ``00_synthetic_objects``: projection, relative poses, diameter.

Each check recomputes the answer independently (OpenCV's projection, the package's weak-label
split, all pairwise distances by brute force) and raises ``AssertionError`` with a hint when
the learner's answer differs.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
from scipy.spatial.distance import cdist

from nerffeat_lite.course.exercise import assert_close, passed
from nerffeat_lite.geometry.poses import object_pose_from_anchor, relative_to_anchor

__all__ = ["check_diameter", "check_projection", "check_relative_poses"]


def _array(value) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().double().numpy()
    return np.asarray(value, dtype=np.float64)


def check_projection(points, K, object_to_camera, pixels) -> None:
    """Exercise 00.1: ``pixels (N, 2)`` must be the projections ``K (R x + t)`` of ``points``.

    Args:
        points: ``(N, 3)`` object points, mm.
        K: ``(3, 3)`` intrinsics.
        object_to_camera: ``(4, 4)`` pose ``[R | t]``.
        pixels: the learner's ``(N, 2)`` pixel coordinates ``(u, v)``.
    """
    points, K, pose, pixels = map(_array, (points, K, object_to_camera, pixels))
    rotation, translation = pose[:3, :3], pose[:3, 3]
    rvec, _ = cv2.Rodrigues(rotation)
    expected, _ = cv2.projectPoints(points, rvec, translation, K, None)
    expected = expected.reshape(-1, 2)
    if pixels.shape == expected.shape and not np.allclose(pixels, expected, atol=1e-6):
        camera = points @ rotation.T + translation
        if np.allclose(pixels, (camera @ K.T)[:, :2], atol=1e-6):
            raise AssertionError(
                "pixels: divide K x_cam by its third component (the depth z) to get (u, v)"
            )
        if np.allclose(pixels, (points @ K.T)[:, :2] / (points @ K.T)[:, 2:], atol=1e-6):
            raise AssertionError("pixels: move the points into the camera (R x + t) before K")
    assert_close("pixels (u, v)", pixels, expected, atol=1e-6, rtol=0.0)
    worst = float(np.abs(pixels - expected).max())
    passed("00.1", f"{len(points)} points agree with cv2.projectPoints to {worst:.1e} px")


def check_relative_poses(absolute, anchor, relative) -> None:
    """Exercise 00.2: ``relative[i]`` must be ``T_i T_0^-1`` for the absolute poses ``T_i``.

    Args:
        absolute: ``(N, 4, 4)`` absolute (object-to-camera) poses ``T_i``.
        anchor: ``(4, 4)`` the anchor's absolute pose ``T_0``.
        relative: the learner's ``(N, 4, 4)`` poses relative to the anchor.
    """
    absolute, anchor, relative = map(_array, (absolute, anchor, relative))
    stacked = torch.from_numpy(np.concatenate([anchor[None], absolute]))
    expected_all, anchor_back = relative_to_anchor(stacked, anchor_index=0)
    expected = expected_all[1:].numpy()
    if relative.shape == expected.shape and not np.allclose(relative, expected, atol=1e-9):
        anchor_inverse = np.linalg.inv(anchor)
        if np.allclose(relative, anchor_inverse @ absolute, atol=1e-9):
            raise AssertionError(
                "relative poses: the order is reversed; T_i T_0^-1 first undoes the anchor pose "
                "(anchor camera -> object), then applies T_i (object -> camera i)"
            )
        if np.allclose(relative, absolute @ anchor, atol=1e-9):
            raise AssertionError("relative poses: multiply by the inverse of the anchor pose")
    assert_close("relative poses", relative, expected, atol=1e-9, rtol=0.0)
    round_trip = object_pose_from_anchor(torch.from_numpy(relative), anchor_back).numpy()
    assert_close("T_rel T_0 (back to absolute)", round_trip, absolute, atol=1e-9, rtol=0.0)
    passed("00.2", f"{len(relative)} poses equal relative_to_anchor; T_rel T_0 gives T back")


def _largest_distance(points: np.ndarray, chunk: int = 1024) -> float:
    """The largest distance between two of ``points``, over all pairs (in blocks of rows)."""
    return max(
        float(cdist(points[start : start + chunk], points).max())
        for start in range(0, len(points), chunk)
    )


def check_diameter(points, diameter) -> None:
    """Exercise 00.3: ``diameter`` must be the largest distance between two of ``points``.

    Args:
        points: ``(N, 3)`` points, mm.
        diameter: the learner's diameter, mm.
    """
    points = _array(points)
    diameter = float(_array(diameter))
    expected = _largest_distance(points)
    if not np.isclose(diameter, expected, rtol=1e-9, atol=1e-9):
        if np.isclose(diameter, np.linalg.norm(points.max(axis=0) - points.min(axis=0))):
            raise AssertionError(
                f"diameter {diameter:.3f}: that is the diagonal of the bounding box, an upper "
                "bound that most shapes do not reach; compare pairs of points"
            )
        if np.isclose(diameter, 2.0 * np.linalg.norm(points, axis=1).max()):
            raise AssertionError(
                f"diameter {diameter:.3f}: twice the largest distance from the origin is only an "
                "upper bound (the farthest point need not have an opposite one); compare pairs"
            )
    assert_close("diameter", diameter, expected, atol=1e-9, rtol=1e-9)
    passed("00.3", f"diameter {diameter:.2f} mm over {len(points)} points")
