"""Evaluate a stage-1 field on held-out views: PSNR, mask IoU, depth error, and its mesh.

Held-out views come from the test split, expressed relative to the training anchor
(`nerffeat_lite.views.load_views` with ``anchor=``). Only `chamfer_to_model` reads the CAD model,
and only to score the extracted mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from nerffeat_lite.bop import BopError
from nerffeat_lite.geometry.mesh import chamfer_distance, extract_mesh, sample_surface
from nerffeat_lite.rendering.images import RenderedImage, render_image
from nerffeat_lite.stage1.train import UNIT_BOX, Stage1Model
from nerffeat_lite.views import PosedViews

__all__ = ["Stage1Metrics", "chamfer_to_model", "evaluate_stage1", "object_mesh", "render_views"]


def render_views(model: Stage1Model, views: PosedViews, n_samples: int = 64) -> list[RenderedImage]:
    """Render every view's crop from the field; depths converted to mm.

    Args:
        model: fitted stage-1 model.
        views: views with poses relative to the model's anchor.
        n_samples: samples per ray.

    Returns:
        One `RenderedImage` per view (colour on black, silhouette, depth in mm).
    """
    poses = torch.as_tensor(model.bounds.normalise_pose(views.world_to_camera.numpy())).float()
    size = views.images.shape[1]
    renders = []
    for K, pose in zip(views.K.float(), poses, strict=True):
        image = render_image(model.renderable, K, pose, size, size, *UNIT_BOX, n_samples=n_samples)
        image.depth = image.depth * model.bounds.scale
        renders.append(image)
    return renders


@dataclass
class Stage1Metrics:
    """Held-out figures, averaged over views.

    Attributes:
        psnr: PSNR (dB) of the rendered crop against the segmented target (whole crop).
        psnr_object: PSNR (dB) over the target mask's pixels only.
        iou: IoU of the rendered silhouette (> 0.5) with the visible mask.
        depth_error_mm: mean absolute depth error (mm) over the pixels, of all views, inside both
            the rendered and the true masks; NaN when they share no pixel (a model that has learnt
            no geometry yet, e.g. the paper's MLP after a few seconds on a busy CPU).
        per_view_psnr: ``(N,)`` PSNR of each view.
    """

    psnr: float
    psnr_object: float
    iou: float
    depth_error_mm: float
    per_view_psnr: np.ndarray

    def as_dict(self) -> dict[str, float]:
        """The averaged figures as a plain dict (for
        `nerffeat_lite.experiments.report.record_metrics`)."""
        return {
            "psnr": self.psnr,
            "psnr_object": self.psnr_object,
            "iou": self.iou,
            "depth_error_mm": self.depth_error_mm,
        }


def _psnr(error: torch.Tensor) -> float:
    return float(-10.0 * torch.log10(error.pow(2).mean().clamp_min(1e-10)))


def evaluate_stage1(
    model: Stage1Model,
    views: PosedViews,
    n_samples: int = 64,
    renders: list[RenderedImage] | None = None,
) -> Stage1Metrics:
    """PSNR, mask IoU and depth error of the field on held-out views (with depth).

    Args:
        model: fitted model.
        views: held-out views relative to the model's anchor, loaded with ``with_depth=True``.
        n_samples: samples per ray.
        renders: renders of ``views`` from `render_views`, to avoid rendering twice.

    Returns:
        `Stage1Metrics`.
    """
    if views.depths is None:
        raise ValueError("evaluation views need depth: load them with with_depth=True")
    renders = renders if renders is not None else render_views(model, views, n_samples)
    psnr, psnr_object, iou, depth_errors = [], [], [], []
    for render, image, mask, depth in zip(
        renders, views.images, views.masks, views.depths, strict=True
    ):
        error = render.colour - image
        psnr.append(_psnr(error))
        psnr_object.append(_psnr(error[mask]))
        predicted = render.silhouette > 0.5
        iou.append(float((predicted & mask).sum() / (predicted | mask).sum()))
        both = predicted & mask & (depth > 0)
        depth_errors.append((render.depth[both] - depth[both]).abs())
    depth_error = torch.cat(depth_errors)
    return Stage1Metrics(
        float(np.mean(psnr)),
        float(np.mean(psnr_object)),
        float(np.mean(iou)),
        float(depth_error.mean()) if depth_error.numel() else float("nan"),
        np.array(psnr),
    )


def object_mesh(model: Stage1Model, resolution: int = 128, level: float = 5.0) -> trimesh.Trimesh:
    """Marching-cubes mesh of the field's density, in the dataset's object frame (mm).

    The mesh is extracted in the normalised frame, mapped to the anchor camera frame by the
    bounds and then to the object frame by the anchor pose (``x_obj = T_0^-1 x_anchor``).

    Args:
        model: fitted model.
        resolution: lattice resolution over the normalised cube.
        level: density iso-level (per normalised unit of length).
    """
    densities = model.field.density_grid(resolution)
    mesh = extract_mesh(densities, level=level, bounds=model.bounds)
    mesh.apply_transform(np.linalg.inv(model.anchor.numpy()))
    return mesh


def chamfer_to_model(
    mesh: trimesh.Trimesh, root: str | Path, obj_id: int, n_points: int = 20000, seed: int = 0
) -> dict[str, float]:
    """Chamfer distance (mm) between a mesh and the dataset's CAD model. Evaluation only.

    Both surfaces are compared as ``n_points`` points drawn uniformly by area on each (vertices
    alone would misjudge coarsely tessellated models such as a 12-triangle box).

    Raises:
        BopError: if ``models/obj_{obj_id:06d}.ply`` is missing or not a triangle mesh.
    """
    path = Path(root) / "models" / f"obj_{obj_id:06d}.ply"
    if not path.is_file():
        raise BopError(path, "missing file")
    model = trimesh.load(path, force="mesh", process=False)
    if not isinstance(model, trimesh.Trimesh) or len(model.faces) == 0:
        raise BopError(path, "not a triangle mesh")
    return chamfer_distance(
        sample_surface(mesh, n_points, seed), sample_surface(model, n_points, seed + 1)
    )
