"""Pose from one image: CNN features -> matches to the feature cloud -> PnP-RANSAC -> object pose.

`PoseEstimator.predict` runs five named steps:

1. **Mask and crop.** The U-Net's mask head on the whole image (largest connected component),
   re-cut ``mask_refinements`` times around the crop's own mask head, or a given mask; then the
   square crop around it at the training crop size, ``K' = S K``, and the U-Net on the crop.
2. **Match.** The crop's mask pixels (at most ``matching.max_matches``) are matched to the cloud
   point with the largest dot product (the InfoNCE score); the best ``keep_fraction`` are kept.
   With ``candidates`` > 1, or a symmetry found in the cloud (`nerffeat_lite.inference.
   cloud_symmetry`), each pixel is paired with several points (`nerffeat_lite.inference.
   candidates`).
3. **Solve.** PnP-RANSAC (`nerffeat_lite.inference.pnp`) with ``K'``; the cloud is stored in
   the dataset's object frame (the anchor transfer is folded into it), so PnP returns the
   object-to-camera pose. Then re-matching (`nerffeat_lite.inference.rematch`) and, with
   ``silhouette_range`` > 0, the silhouette distance correction. With ``hypotheses`` > 1 this
   step runs once per RANSAC seed.
4. **Select.** Of several hypotheses, the pose whose NeRF silhouette overlaps the crop's mask
   best (`nerffeat_lite.inference.nerf_checks`).
5. **Correct** (RGB-D, the paper's Ours(D)): the translation shifted along the camera's z axis
   by the median of sensor minus rendered NeRF depth.

Steps 3's additions (re-matching, silhouette, hypotheses) and the symmetry go beyond the paper;
``docs/decisions.md`` records the comparisons behind their defaults.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from nerffeat_lite.geometry.crops import SquareCrop, crop_image, crop_mask, square_crop_around_mask
from nerffeat_lite.inference import candidates, nerf_checks
from nerffeat_lite.inference.cloud_frame import object_points
from nerffeat_lite.inference.cloud_symmetry import CloudSymmetry, find_cloud_symmetry
from nerffeat_lite.inference.config import InferenceConfig
from nerffeat_lite.inference.mask_head import head_mask, uncrop_mask
from nerffeat_lite.inference.matching import best_matches
from nerffeat_lite.inference.pnp import PnPConfig, PnPResult, solve_pnp
from nerffeat_lite.inference.prediction import PosePrediction
from nerffeat_lite.inference.rematch import rematch_pose
from nerffeat_lite.inference.timing import StepTimer
from nerffeat_lite.stage2.evaluate import FeatureCloud
from nerffeat_lite.stage2.train import Stage2Model

__all__ = ["PoseEstimator"]

STEPS = ("mask", "cnn", "matching", "pnp", "rematch", "silhouette", "hypotheses", "depth")
"""The timed steps of `PoseEstimator.predict` (``PosePrediction.seconds`` adds ``total``)."""


@dataclass
class _Crop:
    """Step 1's output: the object's mask, the crop, the U-Net's outputs on it."""

    mask: np.ndarray  # (H, W) bool, the mask the crop was cut around
    crop: SquareCrop
    features: torch.Tensor  # (size, size, F)
    logits: torch.Tensor  # (size, size) mask logits
    pixels: torch.Tensor  # (size, size) bool, the crop pixels taken as the object


@dataclass
class _Matches:
    """Step 2's output: the 2D-3D pairs for PnP and the kept pixels for re-matching."""

    pixels: np.ndarray  # (P, 2) crop pixels (u, v), one row per pair
    points: np.ndarray  # (P, 3) object-frame points (mm)
    kept_pixels: np.ndarray  # (M, 2) each kept pixel once
    kept_features: torch.Tensor  # (M, F)
    best_pairs: np.ndarray | None  # the pairs holding each pixel's best match, if several


class PoseEstimator:
    """Estimate object poses from images with a trained stage-2 model and its feature cloud.

    Args:
        model: trained stage-2 model (with its stage 1).
        cloud: feature cloud (normalised frame), e.g. `nerffeat_lite.stage2.evaluate.feature_cloud`.
        config: settings.

    Attributes:
        symmetry: what the search for a symmetry of the cloud found (None when it is off or
            the cloud has fewer than 8 points); `symmetric` says whether it found one.
    """

    symmetry: CloudSymmetry | None = None

    def __init__(
        self, model: Stage2Model, cloud: FeatureCloud, config: InferenceConfig | None = None
    ):
        self.model = model
        self.config = config or InferenceConfig()
        self.crop_size = model.config.crop_size
        self.cloud_points = object_points(model.stage1, cloud.points)
        self.cloud_features = cloud.features.detach().float()
        self._cloud_features_t = self.cloud_features.T.contiguous()  # (F, N): a faster matmul
        extent = np.ptp(self.cloud_points, axis=0) if len(self.cloud_points) else np.zeros(3)
        separation = self.config.matching.candidate_separation
        self._candidate_separation_mm = separation * np.linalg.norm(extent)
        search = self.config.symmetry.search
        if search is not None and len(self.cloud_points) >= 8:
            self.symmetry = find_cloud_symmetry(
                self.cloud_points, self.cloud_features.numpy(), search
            )
        model.cnn.eval()

    @property
    def symmetric(self) -> bool:
        """Whether a symmetry of the cloud was found (and is used)."""
        return self.symmetry is not None and self.symmetry.found

    @property
    def settings(self) -> InferenceConfig:
        """The settings in use: ``config.resolved(symmetric)``."""
        return self.config.resolved(self.symmetric)

    # -- the U-Net -------------------------------------------------------------------------

    @torch.no_grad()
    def _cnn(self, image: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """U-Net on an ``(H, W, 3)`` float image: ``features (H, W, F)``, ``logits (H, W)``."""
        tensor = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))
        features, logits = self.model.cnn(tensor.permute(2, 0, 1)[None])
        return features[0].permute(1, 2, 0), logits[0]

    @torch.no_grad()
    def _mask_logits(self, image: np.ndarray) -> torch.Tensor:
        """``(H, W)`` mask logits of the U-Net on an ``(H, W, 3)`` float image, the same as
        `_cnn`'s; only the mask channel is upsampled."""
        tensor = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))
        outputs = self.model.cnn.strided_outputs(tensor.permute(2, 0, 1)[None])
        return self.model.cnn.upsampled(outputs[:, -1:], *image.shape[:2])[0, 0]

    def _predicted_mask(self, image: np.ndarray) -> np.ndarray:
        """``(H, W)`` bool: the largest component of the mask head's positive logits on the whole
        ``(H, W, 3)`` float image, run at ``config.mask_scale`` of its resolution."""
        height, width = image.shape[:2]
        scale = self.config.mask_scale
        if scale == 1.0:
            return head_mask(self._mask_logits(image).numpy())
        small = (max(1, round(width * scale)), max(1, round(height * scale)))
        logits = self._mask_logits(cv2.resize(image, small, interpolation=cv2.INTER_AREA)).numpy()
        return head_mask(cv2.resize(logits, (width, height)))

    # -- step 1: mask and crop -------------------------------------------------------------

    def _crop(self, image: np.ndarray, mask: np.ndarray, predicted: bool) -> _Crop:
        """The crop around ``mask`` (re-cut around the crop's mask head for a predicted one)
        and the U-Net's outputs on it; a predicted mask is also cut by the crop's logits."""
        margin = self.config.margin
        crop = square_crop_around_mask(mask, self.crop_size, margin)
        for _ in range(self.config.mask_refinements if predicted else 0):
            logits = self._mask_logits(crop_image(image, crop))
            refined = uncrop_mask(head_mask(logits.numpy()), crop, mask.shape)
            if not refined.any():  # no object in the crop, or only past the image's border
                break
            mask = refined
            crop = square_crop_around_mask(mask, self.crop_size, margin)
        features, logits = self._cnn(crop_image(image, crop))
        pixels = torch.from_numpy(crop_mask(mask, crop))
        if predicted:
            pixels = pixels & (logits > 0)
        return _Crop(mask=mask, crop=crop, features=features, logits=logits, pixels=pixels)

    # -- step 2: match ---------------------------------------------------------------------

    def correspondences(
        self, features: torch.Tensor, mask_logits: torch.Tensor
    ) -> tuple[torch.Tensor, np.ndarray]:
        """The 3D point of each masked pixel: the cloud point with the largest dot product.

        Args:
            features: ``(M, F)`` CNN features of the masked crop pixels.
            mask_logits: ``(M,)`` their mask logits (unused here; the regression baseline
                ranks by them).

        Returns:
            ``(M,)`` scores (higher is more confident) and ``(M, 3)`` object-frame points (mm).
        """
        if len(self.cloud_features) == 0:  # a geometry with no surface: nothing to match
            return features.new_zeros(0), np.zeros((0, 3))
        scores, best = best_matches(features, self._cloud_features_t)
        return scores, self.cloud_points[best.numpy()]

    def candidate_points(self, features: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """Each pixel's ``matching.candidates`` best cloud points, ``candidate_separation``
        apart (`nerffeat_lite.inference.candidates.separated_candidates`)."""
        return candidates.separated_candidates(
            features,
            self._cloud_features_t,
            self.cloud_points,
            self.config.matching.candidates,
            self._candidate_separation_mm,
        )

    def symmetric_candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each pixel's best match and its copies under the found symmetry
        (`nerffeat_lite.inference.candidates.symmetric_copies`)."""
        return candidates.symmetric_copies(points, self.symmetry, self.config.symmetry.copies)

    def _match(self, cropped: _Crop) -> _Matches:
        features = cropped.features
        rows, cols = torch.nonzero(cropped.pixels, as_tuple=True)
        settings = self.settings.matching
        if len(rows) > settings.max_matches:
            every = torch.linspace(0, len(rows) - 1, settings.max_matches).round().long()
            rows, cols = rows[every], cols[every]
        scores, points = self.correspondences(features[rows, cols], cropped.logits[rows, cols])
        keep = torch.argsort(scores, descending=True)[
            : max(1, int(len(scores) * settings.keep_fraction))
        ]
        pixels = torch.stack([cols, rows], dim=-1)[keep].double().numpy()
        points = points[keep.numpy()]
        kept_pixels, kept_features = pixels, features[rows, cols][keep]
        best_pairs = None
        if self.symmetric or settings.candidates > 1:
            if self.symmetric:
                pairs, points = self.symmetric_candidates(points)
            else:
                pairs, points = self.candidate_points(kept_features)
            pixels = pixels[pairs]
            best_pairs = np.unique(pairs, return_index=True)[1]  # each pixel's pairs: best first
        return _Matches(pixels, points, kept_pixels, kept_features, best_pairs)

    # -- step 3: solve ---------------------------------------------------------------------

    def match_pool(self, features: torch.Tensor, k: int) -> np.ndarray:
        """``(M, k, 3)`` each pixel's ``k`` best cloud points (object frame, mm), or with a found
        symmetry the copies of its best ``symmetry.rematch_pool`` ones
        (`nerffeat_lite.inference.candidates.match_pool`)."""
        if self.symmetric:
            k = self.config.symmetry.rematch_pool
        symmetry = self.symmetry if self.symmetric else None
        return candidates.match_pool(
            features, self._cloud_features_t, self.cloud_points, k, symmetry
        )

    def rematched(
        self, pose: np.ndarray, pixels: np.ndarray, features: torch.Tensor, K_crop: np.ndarray
    ) -> np.ndarray:
        """The pose after re-matching (`nerffeat_lite.inference.rematch`), on at most
        ``rematch.pixels`` of the ``(M, 2)`` kept crop pixels and their ``(M, F)`` features.

        Returns:
            ``(4, 4)`` the refined pose (the given one when too few pixels agree with it).
        """
        settings = self.settings.rematch
        if len(pixels) > settings.pixels:
            every = np.linspace(0, len(pixels) - 1, settings.pixels).round().astype(np.int64)
            pixels, features = pixels[every], features[torch.from_numpy(every)]
        pool = self.match_pool(features, settings.pool)
        if pool.shape[1] == 0:
            return pose
        return rematch_pose(
            pose,
            pixels,
            pool,
            K_crop,
            settings.thresholds_px,
            self.settings.pnp.min_inliers,
            settings.object_space,
        ).pose

    def silhouette_iou(
        self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, mask: np.ndarray
    ) -> float:
        """IoU of the NeRF's silhouette at ``pose`` with the crop's ``(size, size)`` bool
        ``mask`` (`nerffeat_lite.inference.nerf_checks.silhouette_iou`)."""
        return nerf_checks.silhouette_iou(
            self.model.stage1, pose, crop, K_crop, mask, self.config.depth_samples
        )

    def silhouette_corrected(
        self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, mask: np.ndarray
    ) -> np.ndarray:
        """The pose moved along its viewing ray to where the NeRF's silhouette fits the crop's
        ``mask`` best, within ``settings.silhouette_range`` of its distance
        (`nerffeat_lite.inference.nerf_checks.silhouette_corrected`)."""
        return nerf_checks.silhouette_corrected(
            self.model.stage1,
            pose,
            crop,
            K_crop,
            mask,
            self.settings.silhouette_range,
            self.config.depth_samples,
        )

    def _solve(
        self,
        matches: _Matches,
        crop: SquareCrop,
        K_crop: np.ndarray,
        mask: np.ndarray,
        pnp: PnPConfig,
        timer: StepTimer,
    ) -> tuple[PnPResult, np.ndarray | None]:
        """One hypothesis: PnP-RANSAC with ``pnp``, re-matching, the silhouette correction
        against the crop's ``(size, size)`` bool ``mask``; ``(PnPResult, pose or None)``."""
        with timer("pnp"):
            result = solve_pnp(matches.points, matches.pixels, K_crop, pnp)
        if not result.success:
            return result, None
        pose = result.pose.copy()
        with timer("rematch"):
            if self.settings.rematch.pool > 0:
                pose = self.rematched(pose, matches.kept_pixels, matches.kept_features, K_crop)
        with timer("silhouette"):
            if self.settings.silhouette_range > 0:
                pose = self.silhouette_corrected(pose, crop, K_crop, mask)
        return result, pose

    # -- step 4: select --------------------------------------------------------------------

    def _select(
        self,
        found: list[tuple[PnPResult, np.ndarray]],
        crop: SquareCrop,
        K_crop: np.ndarray,
        mask: np.ndarray,
    ) -> tuple[PnPResult, np.ndarray]:
        """The hypothesis whose NeRF silhouette overlaps ``mask`` best (ties: the first)."""
        if len(found) == 1:
            return found[0]
        overlaps = [self.silhouette_iou(pose, crop, K_crop, mask) for _, pose in found]
        return found[int(np.argmax(overlaps))]

    # -- step 5: correct -------------------------------------------------------------------

    def depth_corrected(
        self, prediction: PosePrediction, K: np.ndarray, depth_mm: np.ndarray
    ) -> PosePrediction:
        """The RGB-D variant of an RGB prediction, given the image's ``(3, 3)`` intrinsics and
        ``(H, W)`` sensor depth in mm (`nerffeat_lite.inference.nerf_checks.depth_corrected`)."""
        return nerf_checks.depth_corrected(
            self.model.stage1, prediction, K, depth_mm, self.config.depth_samples
        )

    # -- the whole image -------------------------------------------------------------------

    def predict(
        self,
        rgb: np.ndarray,
        K: np.ndarray,
        mask: np.ndarray | None = None,
        depth_mm: np.ndarray | None = None,
    ) -> PosePrediction:
        """Estimate the object's pose in one image.

        Args:
            rgb: ``(H, W, 3)`` uint8 RGB image.
            K: ``(3, 3)`` intrinsics.
            mask: ``(H, W)`` bool object mask, or None to predict it with the mask head.
            depth_mm: ``(H, W)`` sensor depth in mm (0 = unknown) for the RGB-D variant.

        Returns:
            `PosePrediction` (``success`` False when no mask, too few matches or no PnP pose).
        """
        if rgb.ndim != 3 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be an (H, W, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"K must have shape (3, 3), got {K.shape}")
        for name, array in (("mask", mask), ("depth_mm", depth_mm)):
            if array is not None and array.shape != rgb.shape[:2]:
                raise ValueError(f"{name} must have shape {rgb.shape[:2]}, got {array.shape}")
        timer = StepTimer(*STEPS)
        with timer("mask"):
            image = rgb.astype(np.float32) / 255.0
            predicted = mask is None
            mask = self._predicted_mask(image) if predicted else mask.astype(bool)
        if not mask.any():
            return self._failure(timer, mask=mask)
        with timer("cnn"):
            cropped = self._crop(image, mask, predicted)
        with timer("matching"):
            matches = self._match(cropped)
        crop, crop_pixels = cropped.crop, cropped.pixels.numpy()
        K_crop = crop.intrinsics(K)
        pnp = self.settings.pnp
        solved = [
            self._solve(
                matches,
                crop,
                K_crop,
                crop_pixels,
                dataclasses.replace(pnp, seed=pnp.seed + offset),
                timer,
            )
            for offset in range(self.settings.hypotheses)
        ]
        found = [(result, pose) for result, pose in solved if pose is not None]
        if not found:
            return self._failure(
                timer,
                mask=cropped.mask,
                crop=crop,
                pixels=matches.pixels,
                points=matches.points,
                inliers=solved[0][0].inliers,
                best_pairs=matches.best_pairs,
            )
        with timer("hypotheses"):
            result, pose = self._select(found, crop, K_crop, crop_pixels)
        prediction = PosePrediction(
            success=True,
            pose=pose,
            score=float(len(result.inliers)),
            crop=crop,
            mask=cropped.mask,
            pixels=matches.pixels,
            points=matches.points,
            inliers=result.inliers,
            depth_shift_mm=0.0,
            seconds=timer.finish(),
            crop_mask=crop_pixels,
            best_pairs=matches.best_pairs,
        )
        return prediction if depth_mm is None else self.depth_corrected(prediction, K, depth_mm)

    @staticmethod
    def _failure(
        timer: StepTimer,
        mask: np.ndarray,
        crop: SquareCrop | None = None,
        pixels: np.ndarray | None = None,
        points: np.ndarray | None = None,
        inliers: np.ndarray | None = None,
        best_pairs: np.ndarray | None = None,
    ) -> PosePrediction:
        return PosePrediction(
            success=False,
            pose=np.full((4, 4), np.nan),
            score=0.0,
            crop=crop,
            mask=mask,
            pixels=np.zeros((0, 2)) if pixels is None else pixels,
            points=np.zeros((0, 3)) if points is None else points,
            inliers=np.zeros(0, dtype=np.int64) if inliers is None else inliers,
            depth_shift_mm=0.0,
            seconds=timer.finish(),
            best_pairs=best_pairs,
        )
