"""The frozen NeRF rendered at an estimated pose: silhouette overlap, silhouette distance
correction and the RGB-D depth shift.

Every function renders stage 1 over a crop (intrinsics ``K_crop``) with the object at a
``(4, 4)`` object-to-camera pose in mm, through the anchor frame the NeRF was fitted in.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from nerffeat_lite.geometry.cameras import invert_pose
from nerffeat_lite.geometry.crops import SquareCrop, crop_image
from nerffeat_lite.inference.prediction import PosePrediction
from nerffeat_lite.inference.silhouette_depth import best_distance_scale, distance_factors
from nerffeat_lite.inference.timing import StepTimer
from nerffeat_lite.rendering.images import RenderedImage, render_image
from nerffeat_lite.stage1.train import UNIT_BOX, Stage1Model
from nerffeat_lite.stage2.surface import SURFACE_QUANTILE

__all__ = [
    "depth_corrected",
    "depth_shift",
    "render_at_pose",
    "silhouette_corrected",
    "silhouette_iou",
]


@torch.no_grad()
def render_at_pose(
    stage1: Stage1Model, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, samples: int
) -> RenderedImage:
    """The NeRF over the ``crop`` with the object at ``pose``; depth in normalised units, at the
    surface point's weight fraction (`nerffeat_lite.stage2.surface.SURFACE_QUANTILE`), as the
    cloud's; ``samples`` per ray."""
    anchor_to_camera = torch.as_tensor(pose) @ invert_pose(stage1.anchor[None].double())[0]
    normalised = torch.as_tensor(stage1.bounds.normalise_pose(anchor_to_camera[None].numpy()))
    return render_image(
        stage1.renderable,
        torch.as_tensor(K_crop).float(),
        normalised[0].float(),
        crop.size,
        crop.size,
        *UNIT_BOX,
        n_samples=samples,
        depth_quantile=SURFACE_QUANTILE,
    )


def silhouette_iou(
    stage1: Stage1Model,
    pose: np.ndarray,
    crop: SquareCrop,
    K_crop: np.ndarray,
    mask: np.ndarray,
    samples: int,
) -> float:
    """IoU of the NeRF's silhouette (opacity above 0.5) at ``pose`` with the ``(size, size)``
    bool ``mask``; 0 for a pose behind the camera."""
    if pose[2, 3] <= 0:
        return 0.0
    silhouette = render_at_pose(stage1, pose, crop, K_crop, samples).silhouette.numpy() > 0.5
    union = np.count_nonzero(silhouette | mask)
    return float(np.count_nonzero(silhouette & mask) / union) if union else 0.0


def silhouette_corrected(
    stage1: Stage1Model,
    pose: np.ndarray,
    crop: SquareCrop,
    K_crop: np.ndarray,
    mask: np.ndarray,
    max_change: float,
    samples: int,
) -> np.ndarray:
    """The pose moved along the ray through the object's origin to where the NeRF's silhouette
    fits the ``(size, size)`` bool ``mask`` best (`nerffeat_lite.inference.silhouette_depth`),
    within ``max_change`` of its distance.

    Returns:
        ``(4, 4)`` the pose with its translation scaled (a copy; the pose itself when the
        object is not in front of the camera).
    """
    if pose[2, 3] <= 0:  # behind the camera: nothing to compare
        return pose
    silhouette = render_at_pose(stage1, pose, crop, K_crop, samples).silhouette.numpy()
    centre = K_crop @ pose[:3, 3]
    scale, _ = best_distance_scale(
        silhouette,
        mask,
        (centre[0] / centre[2], centre[1] / centre[2]),
        distance_factors(max_change),
    )
    corrected = pose.copy()
    corrected[:3, 3] *= scale
    return corrected


def depth_shift(
    stage1: Stage1Model,
    pose: np.ndarray,
    crop: SquareCrop,
    K_crop: np.ndarray,
    sensor: np.ndarray,
    samples: int,
) -> float:
    """Median of sensor minus rendered NeRF depth (mm) where both are known, else 0.

    ``sensor`` is the crop's ``(size, size)`` depth in mm, zeroed outside the object's mask so
    that occluders do not pull the median."""
    render = render_at_pose(stage1, pose, crop, K_crop, samples)
    rendered = render.depth.numpy() * stage1.bounds.scale
    both = (render.silhouette.numpy() > 0.5) & (sensor > 0)
    return float(np.median(sensor[both] - rendered[both])) if both.any() else 0.0


def depth_corrected(
    stage1: Stage1Model,
    prediction: PosePrediction,
    K: np.ndarray,
    depth_mm: np.ndarray,
    samples: int,
) -> PosePrediction:
    """The RGB-D variant of an RGB prediction (the paper's Ours(D)).

    The NeRF's depth is rendered at the estimated pose over the prediction's crop, and the
    translation shifted along the camera's z axis by the median of sensor minus rendered depth
    over the crop mask's pixels where both are known. A failed prediction is returned as is.

    Args:
        stage1: the run's stage-1 model.
        prediction: an RGB prediction on the image.
        K: ``(3, 3)`` intrinsics of the image.
        depth_mm: ``(H, W)`` sensor depth in mm (0 = unknown).
        samples: samples per ray of the render.

    Returns:
        The prediction with the corrected pose, ``depth_shift_mm`` and ``seconds["depth"]``.
    """
    if depth_mm.shape != prediction.mask.shape:
        raise ValueError(f"depth_mm must have shape {prediction.mask.shape}, got {depth_mm.shape}")
    if not prediction.success:
        return prediction
    timer = StepTimer("depth")
    with timer("depth"):
        crop = prediction.crop
        sensor = crop_image(depth_mm, crop, nearest=True) * prediction.crop_mask
        shift = depth_shift(stage1, prediction.pose, crop, crop.intrinsics(K), sensor, samples)
        pose = prediction.pose.copy()
        pose[2, 3] += shift
    seconds = {**prediction.seconds, "depth": timer.seconds["depth"]}
    seconds["total"] = prediction.seconds["total"] + timer.seconds["depth"]
    return dataclasses.replace(prediction, pose=pose, depth_shift_mm=shift, seconds=seconds)
