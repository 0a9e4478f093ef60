"""How correspondences treat symmetric configurations (evaluation only: reads the ground truth).

For a symmetric object a pixel has several correct 3D points: the true surface point ``x`` and
its images ``S_k x`` under the object's symmetries. NeRF-Feat is trained without symmetry labels;
the paper observes that its matches are biased towards **one** configuration per image, which is
what PnP-RANSAC needs (a mix of configurations admits no single pose). Three fractions of an
image's matched pixels measure this, each "within ``threshold`` of":

- ``identity``: the true point ``x`` (the plain correspondence accuracy);
- ``any``: some ``S_k x``, chosen per pixel (symmetry-aware accuracy);
- ``single``: ``S_k* x`` for the one ``k*`` that explains most pixels of the image.

``single`` close to ``any`` means the image's matches agree on one configuration; ``any`` far above
``single`` means they mix configurations. A regression network that averages the configurations
scores low on all three (its points lie between the symmetric copies, e.g. inside the object).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from nerffeat_lite.bop import load_depth, load_models_info
from nerffeat_lite.evaluation.metrics import symmetry_transforms
from nerffeat_lite.evaluation.pose_scoring import PoseEvaluation
from nerffeat_lite.geometry.cameras import camera_rays
from nerffeat_lite.geometry.crops import crop_image
from nerffeat_lite.inference.prediction import PosePrediction

__all__ = [
    "SymmetryConsistency",
    "evaluation_consistency",
    "symmetry_consistency",
    "true_object_points",
]


@dataclass(frozen=True)
class SymmetryConsistency:
    """Fractions of one image's matches, see the module docstring.

    Attributes:
        identity, any, single: the three fractions.
        best: index ``k*`` of the configuration that explains most matches.
        count: matched pixels with a known true point.
        pixel_class: ``(M,)`` per match: 0 within the threshold of ``S_k* x``, 1 only of another
            configuration, 2 of none.
    """

    identity: float
    any: float
    single: float
    best: int
    count: int
    pixel_class: np.ndarray


def true_object_points(
    prediction: PosePrediction, depth_mm: np.ndarray, K: np.ndarray, T_m2c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The true object-frame point behind each matched pixel, from the sensor depth.

    Args:
        prediction: an estimate with its crop and matched crop pixels.
        depth_mm: ``(H, W)`` depth of the full image, mm (0 = unknown).
        K: ``(3, 3)`` intrinsics of the full image.
        T_m2c: ``(4, 4)`` ground-truth object-to-camera pose (mm).

    Returns:
        ``(M, 3)`` points (mm, object frame) and ``(M,)`` bool: depth known at the pixel.
    """
    if prediction.crop is None or len(prediction.pixels) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=bool)
    depth = crop_image(depth_mm, prediction.crop, nearest=True)
    u, v = np.round(prediction.pixels).astype(int).T
    z = depth[v, u].astype(np.float64)
    origins, directions = camera_rays(
        torch.as_tensor(prediction.crop.intrinsics(K))[None],
        torch.tensor(np.asarray(T_m2c, dtype=np.float64))[None],
        torch.as_tensor(prediction.pixels, dtype=torch.float64)[None],
    )
    points = (origins + torch.as_tensor(z)[None, :, None] * directions)[0].numpy()
    return points, z > 0


def symmetry_consistency(
    matched: np.ndarray, true: np.ndarray, symmetries: np.ndarray, threshold: float
) -> SymmetryConsistency:
    """The three fractions for one image.

    Args:
        matched: ``(M, 3)`` matched (or regressed) points, object frame, mm.
        true: ``(M, 3)`` true surface points behind the same pixels, mm.
        symmetries: ``(S, 4, 4)`` `nerffeat_lite.evaluation.metrics.symmetry_transforms`, identity
        first.
        threshold: distance under which a match is correct, mm (e.g. 0.1 diameter).

    Returns:
        `SymmetryConsistency` (all zero for ``M = 0``).
    """
    matched, true = np.asarray(matched, np.float64), np.asarray(true, np.float64)
    symmetries = np.asarray(symmetries, np.float64)
    if matched.shape != true.shape or matched.ndim != 2 or matched.shape[-1] != 3:
        raise ValueError(f"matched and true must both be (M, 3), got {matched.shape}, {true.shape}")
    if symmetries.ndim != 3 or symmetries.shape[1:] != (4, 4):
        raise ValueError(f"symmetries must be (S, 4, 4), got {symmetries.shape}")
    if len(matched) == 0:
        return SymmetryConsistency(0.0, 0.0, 0.0, 0, 0, np.zeros(0, dtype=np.int64))
    images = np.einsum("sij,mj->smi", symmetries[:, :3, :3], true) + symmetries[:, None, :3, 3]
    close = np.linalg.norm(images - matched[None], axis=-1) < threshold  # (S, M)
    votes = close.sum(axis=1)
    best = int(np.argmax(votes))
    pixel_class = np.where(close[best], 0, np.where(close.any(axis=0), 1, 2))
    return SymmetryConsistency(
        identity=float(close[0].mean()),
        any=float(close.any(axis=0).mean()),
        single=float(votes[best] / len(matched)),
        best=best,
        count=len(matched),
        pixel_class=pixel_class,
    )


def evaluation_consistency(
    evaluation: PoseEvaluation,
    root,
    obj_id: int,
    part: str = "clean",
    threshold_diameters: float = 0.1,
    max_step_rad: float = 0.02,
) -> list[SymmetryConsistency]:
    """`symmetry_consistency` of every image of one part of an evaluation (images without a
    mask count as all-zero).

    Args:
        evaluation: `nerffeat_lite.evaluation.pose_scoring.evaluate_poses`'s result.
        root: its BOP dataset folder (depth files and models_info are read).
        obj_id: the object.
        part: ``"clean"`` (occluders would hide the true surface), ``"occluded"`` or ``"all"``.
        threshold_diameters: correctness threshold as a fraction of the diameter.
        max_step_rad: discretisation of continuous symmetries.

    Returns:
        One `SymmetryConsistency` per image of the part, in order.
    """
    info = load_models_info(root)[obj_id]
    symmetries = symmetry_transforms(info, max_step_rad)
    results = []
    for k in evaluation.part(part):
        frame, prediction = evaluation.frames[k], evaluation.predictions[k].best_matches_only()
        true, known = true_object_points(
            prediction, load_depth(frame.depth_path, frame.depth_scale), frame.K, frame.T_m2c
        )
        matched = np.asarray(prediction.points, np.float64).reshape(-1, 3)
        results.append(
            symmetry_consistency(
                matched[known], true[known], symmetries, threshold_diameters * info.diameter
            )
        )
    return results
