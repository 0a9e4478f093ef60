"""Surface points behind pixels, from the frozen stage-1 density: what stage 2 attaches features to.

For a pixel of a training view, the surface point is ``x = o + D_q d`` with ``D_q`` the depth
where the ray's blend weights have accumulated the fraction ``q`` of its silhouette
(`nerffeat_lite.rendering.volume.quantile_depth`; z-normalised rays, so ``D_q`` is the camera
depth). A fitted stage-1 density rises over a few millimetres, not at once, so the weights spread
over that ramp and the expected depth ``sum_i w_i s_i / S`` lies behind the surface, while
``q = 0.2`` lies on it (see docs/decisions.md). A cloud that lies inside the object shrinks its
projection, and PnP moves the object towards the camera to make up for it. The geometry is frozen
in stage 2, so the points are computed once per view and cached; the feature field is then
evaluated directly at them (one evaluation per pixel instead of several along the ray, as the
paper's code does).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from nerffeat_lite.geometry.cameras import camera_rays, pixel_grid
from nerffeat_lite.rendering.images import render_image
from nerffeat_lite.stage1.train import UNIT_BOX, Stage1Model
from nerffeat_lite.views import PosedViews

__all__ = ["SURFACE_QUANTILE", "SurfaceMaps", "surface_maps", "thin_points"]

SURFACE_QUANTILE = 0.2  # the weight fraction at the surface (see the module docstring)


@dataclass
class SurfaceMaps:
    """Per-pixel surface points of ``N`` square views of side ``R``.

    Attributes:
        points: ``(N, R, R, 3)`` float32 surface points in the normalised frame (0 where invalid).
        valid: ``(N, R, R)`` bool: inside the view's mask and on the rendered object
            (silhouette > 0.5).
    """

    points: torch.Tensor
    valid: torch.Tensor

    def pool(self) -> torch.Tensor:
        """``(M, 3)`` every valid surface point of every view."""
        return self.points[self.valid]


@torch.no_grad()
def surface_maps(
    model: Stage1Model,
    views: PosedViews,
    n_samples: int = 64,
    quantile: float = SURFACE_QUANTILE,
) -> SurfaceMaps:
    """The surface point of every masked pixel of every view (see the module docstring).

    Args:
        model: fitted stage-1 model (its frame is the one the points are expressed in).
        views: views with poses relative to the model's anchor.
        n_samples: samples per ray.
        quantile: the fraction of the ray's weight in front of its surface point, in (0, 1).

    Returns:
        `SurfaceMaps`.
    """
    size = views.images.shape[1]
    poses = torch.as_tensor(model.bounds.normalise_pose(views.world_to_camera.numpy())).float()
    pixels = pixel_grid(size, size, dtype=torch.float32)
    points, valid = [], []
    for K, pose, mask in zip(views.K.float(), poses, views.masks, strict=True):
        render = render_image(
            model.renderable,
            K,
            pose,
            size,
            size,
            *UNIT_BOX,
            n_samples=n_samples,
            depth_quantile=quantile,
        )
        origins, directions = camera_rays(K[None], pose[None], pixels[None])
        depth = render.depth.reshape(-1, 1)
        points.append((origins[0] + depth * directions[0]).reshape(size, size, 3))
        valid.append(mask & (render.silhouette > 0.5))
    valid = torch.stack(valid)
    return SurfaceMaps(points=torch.stack(points) * valid[..., None], valid=valid)


def thin_points(points: torch.Tensor, spacing: float) -> torch.Tensor:
    """Keep one point per cubic cell of side ``spacing``: the one nearest the cell's centre.

    De-duplicates the surface points seen from many views (neighbouring views see the same
    surface) and evens out their density.

    Args:
        points: ``(M, 3)`` points.
        spacing: cell side (> 0), in the points' unit.

    Returns:
        ``(K, 3)`` points, ``K <= M``, in a deterministic order (by cell).
    """
    if points.ndim != 2 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (M, 3), got {tuple(points.shape)}")
    if not spacing > 0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    if points.shape[0] == 0:
        return points
    cells = torch.floor(points / spacing).long()
    distance = (points - (cells + 0.5) * spacing).norm(dim=-1)
    _, cell_index = torch.unique(cells, dim=0, return_inverse=True)
    # Order by (cell, distance): the first point of each cell is the one nearest its centre.
    order = torch.argsort(distance)
    order = order[torch.argsort(cell_index[order], stable=True)]
    first = torch.ones_like(order, dtype=torch.bool)
    first[1:] = cell_index[order][1:] != cell_index[order][:-1]
    return points[order[first]]
