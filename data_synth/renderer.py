"""CPU ray-casting renderer: one ray per pixel through its integer centre, first hit with Embree.

Pixel ``(u, v)`` looks along ``d = K^-1 [u, v, 1]`` (camera frame, ``d_z = 1``), so the ray
parameter at the hit is the camera depth ``z``. Colour is the albedo at the object-frame hit point
times a headlight term ``a + (1 - a) |n . w|`` (``w`` the unit ray direction, ``n`` the
interpolated shading normal): the light sits at the camera, so a symmetric object looks the same
from symmetric poses.

Example:
    >>> from data_synth.objects import make_object
    >>> from data_synth.views import intrinsics
    >>> import numpy as np
    >>> pose = np.eye(4); pose[2, 3] = 500.0
    >>> view = render(make_object("brick"), intrinsics(64, 48), pose, 64, 48)
    >>> bool(view.mask[24, 32]), round(float(view.depth[24, 32]), 3)
    (True, 480.0)
"""

from dataclasses import dataclass

import numpy as np
import trimesh

from data_synth.objects import SynthObject

DEFAULT_AMBIENT = 0.3


@dataclass
class RenderedView:
    """What the renderer sees of the object alone.

    Attributes:
        rgb: Shaded colour, shape ``(H, W, 3)``, float64 in [0, 1]; 0 off the object.
        depth: Camera z of the first hit, shape ``(H, W)``, in mm; 0 off the object.
        mask: Object silhouette, shape ``(H, W)``, bool.
    """

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray


def _pixel_window(
    mesh: trimesh.Trimesh, K: np.ndarray, pose: np.ndarray, width: int, height: int
) -> tuple[int, int, int, int]:
    """Inclusive pixel box ``(u0, v0, u1, v1)`` that contains the projection of the mesh.

    The mesh lies inside its bounding box, whose projection is the convex hull of the projected
    corners; rays outside the box of those corners cannot hit.
    """
    corners = trimesh.bounds.corners(mesh.bounds) @ pose[:3, :3].T + pose[:3, 3]
    if np.any(corners[:, 2] <= 0):
        return 0, 0, width - 1, height - 1
    pixels = corners @ K.T
    pixels = pixels[:, :2] / pixels[:, 2:]
    u0, v0 = np.floor(pixels.min(axis=0)).astype(int)
    u1, v1 = np.ceil(pixels.max(axis=0)).astype(int)
    return max(u0, 0), max(v0, 0), min(u1, width - 1), min(v1, height - 1)


def _shading_normals(mesh: trimesh.Trimesh, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Vertex normals interpolated barycentrically at ``points (N, 3)`` on ``faces (N,)``."""
    triangles = mesh.triangles[faces]
    weights = trimesh.triangles.points_to_barycentric(triangles, points)
    normals = np.einsum("nk,nkc->nc", weights, mesh.vertex_normals[mesh.faces[faces]])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def render(
    obj: SynthObject,
    K: np.ndarray,
    pose: np.ndarray,
    width: int,
    height: int,
    ambient: float = DEFAULT_AMBIENT,
) -> RenderedView:
    """Render colour, depth and mask of one object with a camera headlight.

    Args:
        obj: The object; its mesh and albedo live in the object frame (mm).
        K: Intrinsics, shape ``(3, 3)``, in pixels.
        pose: Object-to-camera transform, shape ``(4, 4)``, translation in mm.
        width: Image width in pixels.
        height: Image height in pixels.
        ambient: Ambient share ``a`` of the shading, in [0, 1].

    Returns:
        The ``RenderedView`` (colour, depth in mm, mask).
    """
    K = np.asarray(K, dtype=np.float64)
    pose = np.asarray(pose, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    if pose.shape != (4, 4):
        raise ValueError(f"pose must have shape (4, 4), got {pose.shape}")
    if width < 1 or height < 1:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    if not 0.0 <= ambient <= 1.0:
        raise ValueError(f"ambient must lie in [0, 1], got {ambient}")

    rgb = np.zeros((height, width, 3))
    depth = np.zeros((height, width))
    mask = np.zeros((height, width), dtype=bool)

    u0, v0, u1, v1 = _pixel_window(obj.mesh, K, pose, width, height)
    if u0 > u1 or v0 > v1:
        return RenderedView(rgb, depth, mask)
    us, vs = np.meshgrid(np.arange(u0, u1 + 1), np.arange(v0, v1 + 1))
    pixels = np.stack([us.ravel(), vs.ravel(), np.ones(us.size)], axis=1)
    rays_cam = pixels @ np.linalg.inv(K).T  # (N, 3), z = 1

    rotation, translation = pose[:3, :3], pose[:3, 3]
    origin = -rotation.T @ translation
    rays_obj = rays_cam @ rotation  # R^T d for each row
    origins = np.broadcast_to(origin, rays_obj.shape)
    faces, ray_ids = obj.mesh.ray.intersects_id(origins, rays_obj, multiple_hits=False)
    if len(ray_ids) == 0:
        return RenderedView(rgb, depth, mask)

    # Exact float64 ray-plane hit; with d_z = 1 in the camera frame the parameter is the depth.
    face_normals = obj.mesh.face_normals[faces]
    on_plane = obj.mesh.triangles[faces, 0] - origin
    denom = np.einsum("nc,nc->n", face_normals, rays_obj[ray_ids])
    keep = np.abs(denom) > 1e-9  # drop rays grazing their face's plane
    faces, ray_ids = faces[keep], ray_ids[keep]
    hit_depth = np.einsum("nc,nc->n", face_normals[keep], on_plane[keep]) / denom[keep]
    points = origin + hit_depth[:, None] * rays_obj[ray_ids]

    view_dirs = rays_obj[ray_ids] / np.linalg.norm(rays_obj[ray_ids], axis=1, keepdims=True)
    normals = _shading_normals(obj.mesh, faces, points)
    shade = ambient + (1.0 - ambient) * np.abs(np.einsum("nc,nc->n", normals, view_dirs))

    rows, cols = vs.ravel()[ray_ids], us.ravel()[ray_ids]
    rgb[rows, cols] = obj.albedo_fn(points) * shade[:, None]
    depth[rows, cols] = hit_depth
    mask[rows, cols] = True
    return RenderedView(rgb, depth, mask)
