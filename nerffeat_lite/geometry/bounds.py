"""The object's bounding volume from masks and camera poses alone (no CAD model), and the
normalised frame the fields work in.

Three steps, all in the world frame of the poses (in practice the anchor camera frame, mm):

1. *Coarse sphere.* The centre ``c0`` is the least-squares intersection of the rays through the
   mask centroids, ``c0 = argmin_x sum_i ||(I - d_i d_i^T)(x - o_i)||^2`` for camera centres
   ``o_i`` and unit directions ``d_i``. Its radius back-projects each mask's extent: ``r_i = e_i
   z_i / f_i`` with ``e_i`` the largest distance (px) from the projected centre to a corner of the
   mask box, ``z_i`` the centre's depth and ``f_i`` the smaller focal length;
   ``r0 = coarse_factor * max_i r_i``.
2. *Visual hull.* A voxel of the lattice over the cube ``c0 +- r0`` survives when, in every view
   where its centre projects inside the image (and in front of the camera), that pixel lies within
   ``dilation_px + rho_i`` pixels of the mask, ``rho_i = (sqrt(3) / 2) h f_i / z`` being the
   projected half-diagonal of a voxel of side ``h``: a voxel is only carved when no part of it can
   be inside the silhouette. It must also be seen by at least one view. If the hull touches the
   cube's border, the cube is doubled and carved again.
3. *Box and scale.* The axis-aligned box of the surviving voxel centres, padded by one voxel,
   gives ``centre`` and ``half_extent``; ``scale = margin * max(half_extent)``. The normalised
   frame is ``x_n = (x - centre) / scale``, which puts the object inside ``[-1, 1]^3``.

The hull is a voxel occupancy over ``[-1, 1]^3``, indexed by *voxel centres* in the order
``(x, y, z)``: entry ``[i, j, k]`` is the voxel around ``(-1 + (2 i + 1) / R, -1 + (2 j + 1) / R,
-1 + (2 k + 1) / R)``, see :func:`lattice_points`. (Density grids for marching cubes sample the
lattice that includes the cube's faces instead, see :mod:`nerffeat_lite.geometry.mesh`.)

Example:
    >>> bounds = estimate_bounds(masks, K, relative_poses)  # doctest: +SKIP
    >>> poses_n = bounds.normalise_pose(relative_poses)  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

__all__ = ["Bounds", "carve_visual_hull", "estimate_bounds", "lattice_points"]

#: How often the search cube may be doubled when the hull touches its border.
_MAX_GROWTH = 3


def lattice_points(resolution: int) -> np.ndarray:
    """Voxel centres of a ``R^3`` lattice over ``[-1, 1]^3``, index order ``(x, y, z)``.

    Args:
        resolution: voxels per axis ``R`` (>= 2).

    Returns:
        ``(R, R, R, 3)`` float64 array; ``[i, j, k]`` is ``-1 + (2 (i, j, k) + 1) / R``.

    Example:
        >>> lattice_points(2)[1, 0, 0].tolist()
        [0.5, -0.5, -0.5]
    """
    if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer):
        raise ValueError(f"resolution must be an int, got {resolution!r}")
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    ticks = (2.0 * np.arange(resolution) + 1.0) / resolution - 1.0
    return np.stack(np.meshgrid(ticks, ticks, ticks, indexing="ij"), axis=-1)


def _check_views(
    masks: np.ndarray, K: np.ndarray, world_to_camera: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check shapes, dtypes and values of the views; return them as numpy arrays."""
    masks = np.asarray(masks)
    K = np.asarray(K, dtype=np.float64)
    world_to_camera = np.asarray(world_to_camera, dtype=np.float64)
    if masks.ndim != 3 or masks.dtype != bool:
        raise ValueError(f"masks must be a (N, H, W) bool array, got {masks.dtype} {masks.shape}")
    n = masks.shape[0]
    if K.shape != (n, 3, 3):
        raise ValueError(f"K must have shape (N={n}, 3, 3), got {K.shape}")
    if world_to_camera.shape != (n, 4, 4):
        raise ValueError(
            f"world_to_camera must have shape (N={n}, 4, 4), got {world_to_camera.shape}"
        )
    if not (np.isfinite(K).all() and np.isfinite(world_to_camera).all()):
        raise ValueError("K and world_to_camera must be finite")
    if (np.abs(np.linalg.det(K)) < 1e-12).any():
        raise ValueError("K is singular")
    if not (K[:, 2] == [0.0, 0.0, 1.0]).all():
        raise ValueError("K must have the last row (0, 0, 1)")
    empty = np.flatnonzero(~masks.any(axis=(1, 2)))
    if empty.size:
        raise ValueError(f"masks {empty.tolist()} are empty: every view must see the object")
    return masks, K, world_to_camera


def carve_visual_hull(
    masks: np.ndarray,
    K: np.ndarray,
    world_to_camera: np.ndarray,
    centre: np.ndarray,
    half_side: float,
    resolution: int = 64,
    dilation_px: float = 2.0,
    outside_is_empty: bool = True,
) -> np.ndarray:
    """Occupancy of the silhouettes' visual hull on a voxel lattice over a cube.

    A voxel survives when, in every view where its centre projects inside the image with positive
    depth, the nearest pixel lies within ``dilation_px + (sqrt(3) / 2) h f / z`` pixels of the
    mask (``h = 2 half_side / R`` the voxel side, ``f`` the smaller focal length, ``z`` the
    voxel's depth), and at least one view sees it.

    Args:
        masks: ``(N, H, W)`` bool silhouettes.
        K: ``(N, 3, 3)`` intrinsics, pixels.
        world_to_camera: ``(N, 4, 4)`` poses mapping world points into each camera.
        centre: ``(3,)`` cube centre, world units.
        half_side: half the cube's side, world units (> 0).
        resolution: voxels per axis ``R``.
        dilation_px: extra tolerance, pixels (>= 0), for masks a pixel or two too small.
        outside_is_empty: the object lies wholly inside every image, as in the square crops
            around the mask that `nerffeat_lite.views` makes, so a voxel projecting outside an
            image or behind its camera is carved too. Without this, tight crops would leave
            every voxel outside their field of view uncarved.

    Returns:
        ``(R, R, R)`` bool occupancy, index order ``(x, y, z)``; voxel ``[i, j, k]`` is centred at
        ``centre + half_side * lattice_points(R)[i, j, k]``.
    """
    masks, K, world_to_camera = _check_views(masks, K, world_to_camera)
    centre = np.asarray(centre, dtype=np.float64)
    if centre.shape != (3,) or not np.isfinite(centre).all():
        raise ValueError(f"centre must be a finite (3,) vector, got {centre}")
    if not (np.isfinite(half_side) and half_side > 0):
        raise ValueError(f"half_side must be positive, got {half_side}")
    if not dilation_px >= 0:
        raise ValueError(f"dilation_px must be >= 0, got {dilation_px}")
    points = (centre + half_side * lattice_points(resolution)).reshape(-1, 3)
    voxel_radius = np.sqrt(3.0) * half_side / resolution
    alive = np.ones(len(points), dtype=bool)
    seen = np.zeros(len(points), dtype=bool)
    height, width = masks.shape[1:]
    for mask, K_i, pose in zip(masks, K, world_to_camera, strict=True):
        index = np.flatnonzero(alive)
        # K [R | t] x = (z u, z v, z) as the last row of K is (0, 0, 1). einsum, not @: for
        # (M, 3) x (3, 3) products, BLAS threads cost more than they save on a busy CPU.
        projected = np.einsum("mj,ij->mi", points[index], K_i @ pose[:3, :3]) + K_i @ pose[:3, 3]
        z = projected[:, 2]
        front = z > 1e-9 * half_side
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(projected[:, 0] / z)
            v = np.rint(projected[:, 1] / z)
        inside = front & (u >= 0) & (u < width) & (v >= 0) & (v < height)
        # Distance (px) of every pixel to the nearest mask pixel, 0 inside the mask.
        distance = cv2.distanceTransform(
            (~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
        )
        focal = min(K_i[0, 0], K_i[1, 1])
        rows, cols = v[inside].astype(np.intp), u[inside].astype(np.intp)
        tolerance = dilation_px + voxel_radius * focal / z[inside]
        carved = distance[rows, cols] > tolerance
        seen[index[inside]] = True
        alive[index[inside][carved]] = False
        if outside_is_empty:
            alive[index[~inside]] = False
    return (alive & seen).reshape((resolution,) * 3)


def _coarse_sphere(
    masks: np.ndarray, K: np.ndarray, world_to_camera: np.ndarray
) -> tuple[np.ndarray, float]:
    """Centre ``(3,)`` and radius of a sphere around the object (see the module docstring)."""
    n = len(masks)
    normal_matrix = np.zeros((3, 3))
    normal_vector = np.zeros(3)
    for mask, K_i, pose in zip(masks, K, world_to_camera, strict=True):
        rows, cols = np.nonzero(mask)
        pixel = np.array([cols.mean(), rows.mean(), 1.0])
        rotation = pose[:3, :3]
        origin = -rotation.T @ pose[:3, 3]
        direction = rotation.T @ np.linalg.solve(K_i, pixel)
        direction /= np.linalg.norm(direction)
        projector = np.eye(3) - np.outer(direction, direction)
        normal_matrix += projector
        normal_vector += projector @ origin
    if n < 2 or np.linalg.cond(normal_matrix) > 1e8:
        raise ValueError(
            "the rays through the mask centroids do not intersect in a point: "
            "need at least two views from different directions"
        )
    centre = np.linalg.solve(normal_matrix, normal_vector)
    radius = 0.0
    for i, (mask, K_i, pose) in enumerate(zip(masks, K, world_to_camera, strict=True)):
        camera = pose[:3, :3] @ centre + pose[:3, 3]
        z = camera[2]
        if z <= 0:
            raise ValueError(
                f"the coarse object centre lies behind camera {i}: masks and poses disagree"
            )
        projected = (K_i @ camera)[:2] / z
        rows = np.flatnonzero(mask.any(axis=1))
        cols = np.flatnonzero(mask.any(axis=0))
        corners = np.array(
            [
                [u, v]
                for u in (cols[0] - 0.5, cols[-1] + 0.5)
                for v in (rows[0] - 0.5, rows[-1] + 0.5)
            ]
        )
        extent_px = np.linalg.norm(corners - projected, axis=1).max()
        radius = max(radius, extent_px * z / min(K_i[0, 0], K_i[1, 1]))
    return centre, radius


def _touches_border(hull: np.ndarray) -> bool:
    """Whether any voxel on a face of the lattice is occupied."""
    return bool(
        hull[0].any() or hull[-1].any() or hull[:, 0].any() or hull[:, -1].any()
        or hull[:, :, 0].any() or hull[:, :, -1].any()
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class Bounds:
    """An object's axis-aligned box and the normalised frame ``x_n = (x - centre) / scale``.

    Arrays are read-only. Equality is identity (arrays do not compare as booleans).

    Attributes:
        centre: ``(3,)`` float64 box centre, world units (mm for BOP poses).
        half_extent: ``(3,)`` float64 half side lengths of the box, world units.
        scale: world units per normalised unit, ``margin * max(half_extent)``.
        hull: ``(R, R, R)`` bool visual-hull occupancy over the normalised cube ``[-1, 1]^3``,
            index order ``(x, y, z)`` at :func:`lattice_points`, or None.
    """

    centre: np.ndarray
    half_extent: np.ndarray
    scale: float
    hull: np.ndarray | None = None

    def __post_init__(self) -> None:
        centre = np.array(self.centre, dtype=np.float64)
        half_extent = np.array(self.half_extent, dtype=np.float64)
        if centre.shape != (3,) or half_extent.shape != (3,):
            raise ValueError(
                f"centre and half_extent must have shape (3,), got {centre.shape}, "
                f"{half_extent.shape}"
            )
        if not (np.isfinite(centre).all() and np.isfinite(half_extent).all()):
            raise ValueError("centre and half_extent must be finite")
        if not (half_extent > 0).all():
            raise ValueError(f"half_extent must be positive, got {half_extent}")
        if not (np.isfinite(self.scale) and self.scale >= half_extent.max()):
            raise ValueError(
                f"scale must be finite and >= max(half_extent) = {half_extent.max()}, "
                f"got {self.scale}"
            )
        for array in (centre, half_extent):
            array.setflags(write=False)
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "half_extent", half_extent)
        object.__setattr__(self, "scale", float(self.scale))
        if self.hull is not None:
            hull = np.array(self.hull, dtype=bool)
            if hull.ndim != 3 or len(set(hull.shape)) != 1 or hull.shape[0] < 2:
                raise ValueError(f"hull must have shape (R, R, R) with R >= 2, got {hull.shape}")
            hull.setflags(write=False)
            object.__setattr__(self, "hull", hull)

    def to_normalised(self, points):
        """World points to the normalised frame, ``(x - centre) / scale``.

        Args:
            points: ``(..., 3)`` world points, numpy array or tensor.

        Returns:
            ``(..., 3)`` normalised points, of the input's kind.
        """
        _check_points(points)
        return (points - _like(self.centre, points)) / self.scale

    def from_normalised(self, points):
        """Normalised points back to the world frame, ``centre + scale * x_n``.

        Args:
            points: ``(..., 3)`` normalised points, numpy array or tensor.

        Returns:
            ``(..., 3)`` world points, of the input's kind.
        """
        _check_points(points)
        return points * self.scale + _like(self.centre, points)

    def normalise_pose(self, world_to_camera):
        """Poses from the normalised frame into cameras whose units are also divided by ``scale``.

        ``R (centre + s x_n) + t = s (R x_n + (R centre + t) / s)``, so the pose is
        ``[R | (R centre + t) / s]``: depths along z-normalised rays come out in normalised units.

        Args:
            world_to_camera: ``(N, 4, 4)`` world-to-camera poses, numpy array or tensor.

        Returns:
            ``(N, 4, 4)`` normalised-frame-to-camera poses, of the input's kind.
        """
        if world_to_camera.ndim != 3 or tuple(world_to_camera.shape[-2:]) != (4, 4):
            raise ValueError(
                f"world_to_camera must have shape (N, 4, 4), got {tuple(world_to_camera.shape)}"
            )
        centre = _like(self.centre, world_to_camera)
        poses = (
            world_to_camera.clone()
            if isinstance(world_to_camera, torch.Tensor)
            else np.array(world_to_camera, dtype=np.float64)
        )
        poses[:, :3, 3] = (world_to_camera[:, :3, :3] @ centre + world_to_camera[:, :3, 3]) / (
            self.scale
        )
        return poses

    @property
    def normalised_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The box in the normalised frame: ``(-half_extent / scale, half_extent / scale)``."""
        return -self.half_extent / self.scale, self.half_extent / self.scale

    def hull_contains(self, points: torch.Tensor) -> torch.Tensor:
        """Whether normalised points fall in an occupied hull voxel (False outside the cube).

        Args:
            points: ``(..., 3)`` normalised points.

        Returns:
            ``(...)`` bool tensor on the points' device.
        """
        if self.hull is None:
            raise ValueError("these bounds carry no hull")
        _check_points(points)
        resolution = self.hull.shape[0]
        index = torch.floor((points + 1.0) * (resolution / 2.0)).long()
        valid = ((index >= 0) & (index < resolution)).all(dim=-1)
        index = index.clamp(0, resolution - 1)
        hull = torch.tensor(self.hull, device=points.device)
        return valid & hull[index[..., 0], index[..., 1], index[..., 2]]

    def to_dict(self) -> dict:
        """Plain values and tensors for a checkpoint (see :func:`nerffeat_lite.checkpoints`)."""
        return {
            "centre": self.centre.tolist(),
            "half_extent": self.half_extent.tolist(),
            "scale": self.scale,
            "hull": None if self.hull is None else torch.from_numpy(self.hull.copy()),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Bounds:
        """Rebuild bounds from :meth:`to_dict` output."""
        missing = sorted({"centre", "half_extent", "scale"} - set(data))
        if missing:
            raise ValueError(f"bounds dict lacks keys {missing}")
        hull = data.get("hull")
        if isinstance(hull, torch.Tensor):
            hull = hull.cpu().numpy()
        return cls(data["centre"], data["half_extent"], data["scale"], hull)


def _like(vector: np.ndarray, points):
    """``vector`` as an array of ``points``' kind (for a tensor: its dtype and device)."""
    if isinstance(points, torch.Tensor):
        return torch.tensor(vector, dtype=points.dtype, device=points.device)
    return vector


def _check_points(points) -> None:
    """Raise ``ValueError`` unless ``points`` has shape ``(..., 3)``."""
    if points.ndim < 1 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {tuple(points.shape)}")


def estimate_bounds(
    masks: np.ndarray,
    K: np.ndarray,
    world_to_camera: np.ndarray,
    resolution: int = 64,
    margin: float = 1.1,
    *,
    coarse_factor: float = 1.5,
    dilation_px: float = 2.0,
) -> Bounds:
    """The object's box and normalised frame from its silhouettes and camera poses.

    See the module docstring for the method. No CAD model or ``models_info`` is used.

    Args:
        masks: ``(N, H, W)`` bool object masks, none empty.
        K: ``(N, 3, 3)`` intrinsics, pixels.
        world_to_camera: ``(N, 4, 4)`` float64 poses from the world frame (any frame, e.g. the
            anchor camera frame, in mm) into each camera.
        resolution: voxels per axis ``R`` of the carving lattices and of ``Bounds.hull``.
        margin: ``scale / max(half_extent)`` (>= 1): room between the box and the cube's faces.
        coarse_factor: safety factor on the back-projected coarse radius (>= 1).
        dilation_px: carving tolerance in pixels (>= 0), for masks slightly too small.

    Returns:
        The bounds, with ``hull`` carved again on the final normalised cube at ``resolution``.

    Raises:
        ValueError: for mismatched shapes, an empty mask, fewer than two distinct view
            directions, a centre behind a camera, masks and poses that leave no voxel, or a hull
            still touching the search cube after doubling it ``3`` times.
    """
    masks, K, world_to_camera = _check_views(masks, K, world_to_camera)
    if not margin >= 1.0:
        raise ValueError(f"margin must be >= 1, got {margin}")
    if not coarse_factor >= 1.0:
        raise ValueError(f"coarse_factor must be >= 1, got {coarse_factor}")
    centre, radius = _coarse_sphere(masks, K, world_to_camera)
    half_side = coarse_factor * radius
    for _ in range(_MAX_GROWTH + 1):
        hull = carve_visual_hull(
            masks, K, world_to_camera, centre, half_side, resolution, dilation_px
        )
        if not hull.any():
            raise ValueError("no voxel survives carving: the masks and poses are inconsistent")
        if not _touches_border(hull):
            break
        half_side *= 2.0
    else:
        raise ValueError(
            f"the visual hull still reaches the border of the search cube after doubling it "
            f"{_MAX_GROWTH} times: the views do not bound the object (too few or too similar "
            f"viewpoints?)"
        )
    voxel = 2.0 * half_side / resolution
    occupied = (centre + half_side * lattice_points(resolution))[hull]
    low, high = occupied.min(axis=0) - voxel, occupied.max(axis=0) + voxel
    box_centre, half_extent = (low + high) / 2.0, (high - low) / 2.0
    scale = margin * half_extent.max()
    normalised_hull = carve_visual_hull(
        masks, K, world_to_camera, box_centre, scale, resolution, dilation_px
    )
    return Bounds(box_centre, half_extent, scale, normalised_hull)
