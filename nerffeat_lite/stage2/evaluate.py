"""Evaluate stage 2 on held-out views: correspondence accuracy and mask-head IoU.

Held-out crops are cut from the test images with their backgrounds (``load_views(...,
segment=False, with_depth=True)``), around the visible mask, with poses relative to the training
anchor. A masked pixel's correspondence is the point of the feature cloud whose NeRF feature has
the largest dot product with the pixel's CNN feature; it is correct when that point lies within
``0.1`` diameters of the true surface point, which comes from the ground-truth depth
(``x = o + z d`` on the pixel's z-normalised ray, in the anchor frame). Given the object's
symmetries (evaluation only: training never reads them), the match may instead lie near any
symmetric image of the true point (``symmetric_accuracy``). The mask IoU scores the mask the
pipeline takes from the head (`nerffeat_lite.inference.mask_head.head_mask`: the largest component
of the
positive logits), and the raw ``logit > 0`` beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from nerffeat_lite.geometry.cameras import camera_rays, pixel_grid
from nerffeat_lite.inference.mask_head import head_mask
from nerffeat_lite.inference.matching import best_matches
from nerffeat_lite.stage2.surface import SurfaceMaps, thin_points
from nerffeat_lite.stage2.train import Stage2Model
from nerffeat_lite.views import PosedViews

__all__ = ["FeatureCloud", "Stage2Metrics", "cnn_outputs", "evaluate_stage2", "feature_cloud"]


@torch.no_grad()
def cnn_outputs(
    model: Stage2Model, images: torch.Tensor, chunk: int = 16
) -> tuple[torch.Tensor, torch.Tensor]:
    """Run the U-Net on crops, in eval mode (the model's mode is restored afterwards).

    Args:
        model: trained model.
        images: ``(N, R, R, 3)`` crops in [0, 1] (as `PosedViews.images`).
        chunk: images per forward pass.

    Returns:
        ``features (N, R, R, F)`` and ``mask_logits (N, R, R)``.
    """
    if images.ndim != 4 or images.shape[-1] != 3:
        raise ValueError(f"images must have shape (N, R, R, 3), got {tuple(images.shape)}")
    training = model.cnn.training
    model.cnn.eval()
    features, logits = [], []
    for start in range(0, images.shape[0], chunk):
        f, m = model.cnn(images[start : start + chunk].permute(0, 3, 1, 2).contiguous())
        features.append(f.permute(0, 2, 3, 1))
        logits.append(m)
    model.cnn.train(training)
    return torch.cat(features), torch.cat(logits)


@dataclass
class FeatureCloud:
    """Surface points of the object with their NeRF features.

    Attributes:
        points: ``(M, 3)`` points in the normalised frame.
        features: ``(M, F)`` feature-field values at them.
    """

    points: torch.Tensor
    features: torch.Tensor


@torch.no_grad()
def feature_cloud(model: Stage2Model, surfaces: SurfaceMaps, spacing: float = 0.02) -> FeatureCloud:
    """The training views' surface points, thinned to one per cell of ``spacing`` (normalised
    units; 0.02 is 1 % of the cube's side), with their features."""
    points = thin_points(surfaces.pool(), spacing)
    model.feature_field.eval()
    return FeatureCloud(points=points, features=model.feature_field(points))


@dataclass
class Stage2Metrics:
    """Held-out figures.

    Attributes:
        correspondence_accuracy: fraction of masked pixels (with depth) of all views whose
            best-matching cloud point is within ``threshold`` diameters of the true point.
        mask_iou: mean over views of the IoU with the visible mask of the head's mask
            (`nerffeat_lite.inference.mask_head.head_mask`, as inference uses it).
        mask_iou_raw: the same for ``mask logit > 0`` (every component).
        median_error_mm: median distance between matched and true points.
        per_view_accuracy: ``(N,)`` correspondence accuracy of each view.
        symmetric_accuracy: the fraction whose match lies within the threshold of the nearest
            symmetric image ``S x`` of the true point ``x``; None when no symmetries were given.
    """

    correspondence_accuracy: float
    mask_iou: float
    mask_iou_raw: float
    median_error_mm: float
    per_view_accuracy: np.ndarray
    symmetric_accuracy: float | None = None

    def as_dict(self) -> dict[str, float]:
        """The averaged figures as a plain dict."""
        return {
            "correspondence_accuracy": self.correspondence_accuracy,
            "mask_iou": self.mask_iou,
            "mask_iou_raw": self.mask_iou_raw,
            "median_error_mm": self.median_error_mm,
        } | (
            {}
            if self.symmetric_accuracy is None
            else {"symmetric_accuracy": self.symmetric_accuracy}
        )


def true_surface_points(views: PosedViews) -> torch.Tensor:
    """``(N, R, R, 3)`` ground-truth surface points (anchor frame, mm) from the views' depth."""
    if views.depths is None:
        raise ValueError("evaluation views need depth: load them with with_depth=True")
    n, size = views.depths.shape[:2]
    pixels = pixel_grid(size, size, dtype=torch.float64).expand(n, -1, -1)
    origins, directions = camera_rays(views.K, views.world_to_camera, pixels)
    depth = views.depths.reshape(n, -1, 1).double()
    return (origins + depth * directions).reshape(n, size, size, 3).float()


def _iou(predicted: torch.Tensor, truth: torch.Tensor) -> float:
    return float((predicted & truth).sum() / (predicted | truth).sum().clamp_min(1))


@torch.no_grad()
def evaluate_stage2(
    model: Stage2Model,
    views: PosedViews,
    cloud: FeatureCloud,
    diameter_mm: float,
    threshold: float = 0.1,
    symmetries: np.ndarray | None = None,
) -> Stage2Metrics:
    """Correspondence accuracy and mask IoU on held-out views.

    Args:
        model: trained model.
        views: held-out crops with backgrounds and depth, relative to the model's anchor.
        cloud: the feature cloud to match against (`feature_cloud`).
        diameter_mm: object diameter (mm), the unit of the threshold.
        threshold: correct-match distance in diameters.
        symmetries: ``(S, 4, 4)`` the object's symmetry transforms in its own frame (mm),
            e.g. `nerffeat_lite.evaluation.metrics.symmetry_transforms`; they are moved to the
            anchor frame
            by the model's anchor label (``T_0 S T_0^-1``).

    Returns:
        `Stage2Metrics`.
    """
    if not diameter_mm > 0:
        raise ValueError(f"diameter_mm must be positive, got {diameter_mm}")
    truth = true_surface_points(views)
    features, logits = cnn_outputs(model, views.images)
    cloud_world = torch.as_tensor(
        model.stage1.bounds.from_normalised(cloud.points.double())
    ).float()
    cloud_features_t = cloud.features.T.contiguous()
    in_anchor = None
    if symmetries is not None:
        symmetries = np.asarray(symmetries, dtype=np.float64)
        if symmetries.ndim != 3 or symmetries.shape[1:] != (4, 4):
            raise ValueError(f"symmetries must have shape (S, 4, 4), got {symmetries.shape}")
        anchor = model.stage1.anchor.double().numpy()
        in_anchor = torch.as_tensor(anchor @ symmetries @ np.linalg.inv(anchor)).float()
    per_view, errors, ious, raw_ious, symmetric_errors = [], [], [], [], []
    for view_features, view_logits, mask, depth, true_points in zip(
        features, logits, views.masks, views.depths, truth, strict=True
    ):
        pixels = mask & (depth > 0)
        _, best = best_matches(view_features[pixels], cloud_features_t)
        distance = (cloud_world[best] - true_points[pixels]).norm(dim=-1)
        errors.append(distance)
        if in_anchor is not None:
            images = (
                true_points[pixels] @ in_anchor[:, :3, :3].transpose(1, 2)
                + in_anchor[:, None, :3, 3]
            )  # (S, P, 3)
            symmetric_errors.append((cloud_world[best] - images).norm(dim=-1).amin(dim=0))
        per_view.append(float((distance < threshold * diameter_mm).float().mean()))
        ious.append(_iou(torch.from_numpy(head_mask(view_logits.float().numpy())), mask))
        raw_ious.append(_iou(view_logits > 0, mask))
    errors = torch.cat(errors)
    return Stage2Metrics(
        correspondence_accuracy=float((errors < threshold * diameter_mm).float().mean()),
        mask_iou=float(np.mean(ious)),
        mask_iou_raw=float(np.mean(raw_ious)),
        median_error_mm=float(errors.median()),
        per_view_accuracy=np.array(per_view),
        symmetric_accuracy=None
        if in_anchor is None
        else float((torch.cat(symmetric_errors) < threshold * diameter_mm).float().mean()),
    )
