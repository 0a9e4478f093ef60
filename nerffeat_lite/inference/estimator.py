"""Pose from one image: CNN features -> matches to the feature cloud -> PnP-RANSAC -> object pose.

1. **Mask.** The U-Net's mask head on the whole image (the object appears there at about the scale
   of the training crops; optionally at a reduced resolution, ``mask_scale``), largest connected
   component, then re-cut ``mask_refinements`` times around the crop's own mask; or a given mask
   (the dataset's visible mask, ``--mask gt``).
2. **Crop.** The square crop around the mask, resampled to the training crop size, ``K' = S K``.
3. **Features and matches.** The U-Net on the crop; the pixels inside the crop's mask (at most
   ``max_matches``, evenly subsampled) are matched to the cloud point with the largest dot
   product (the InfoNCE score). Matches are ranked by that score and the best ``keep_fraction``
   kept (the paper's code keeps ~80 %). With ``candidates`` = k > 1, each kept pixel is paired
   with its k best-matching cloud points that lie ``candidate_separation`` apart, and PnP sees
   all k pairs: on a symmetric object a pixel's best match may sit on another symmetric copy than
   its neighbours', and the copy that agrees with the rest of the image is then among its pairs
   (no symmetry labels are needed; the other pairs are outliers to RANSAC).
4. **PnP-RANSAC** (`nerffeat_lite.inference.pnp`) between the matched cloud points and the pixels
with
   ``K'``. The cloud is stored in the dataset's object frame (normalised frame -> anchor camera
   frame by the bounds -> object frame by the anchor's label, ``x_obj = T_0^-1 x_anchor``), so PnP
   returns the object-to-camera pose directly: the anchor transfer is folded into the cloud.
   RANSAC's pose is polished on its inliers by SQPnP on the object-space error
   (`nerffeat_lite.inference.pnp.PnPConfig.refine_error`): the matched 3D points, not the pixels,
   carry the
   noise, and a reprojection fit would place the object too far.
5. **Re-matching** (``rematch_pool`` > 0; an addition to the paper,
`nerffeat_lite.inference.rematch`): each
   kept pixel (at most ``rematch_pixels``) re-chooses, among its ``rematch_pool`` best cloud
   matches, the point nearest its reprojection under the PnP pose, and the pose is refined on the
   pixels whose choice agrees (rounds of SQPnP's object-space solve).
6. **Silhouette distance**, optional (``silhouette_range`` > 0; an addition to the paper): the
   NeRF's silhouette is rendered at the PnP pose and the object moved along its viewing ray to
   where that silhouette fits the crop's mask best (`nerffeat_lite.inference.silhouette_depth`).
7. **Hypotheses**, optional (``hypotheses`` > 1; an addition to the paper): steps 4-6 run with
   that many RANSAC seeds, and the pose whose NeRF silhouette overlaps the crop's mask best (IoU)
   is kept. RANSAC's inlier count cannot tell apart the poses of a symmetric object's matches
   (each pixel is paired with many copies), its silhouette can: a pose that is off shows it.
8. **RGB-D** (the paper's Ours(D)), optional: render the NeRF's depth at the estimated pose and
   shift the translation along the camera's z axis by the median difference to the sensor depth.

**A symmetry found in the cloud** (``symmetry``, an addition to the paper): when the estimator is
built, `nerffeat_lite.inference.cloud_symmetry` looks for rotations about one axis that map the
feature
cloud onto itself (no symmetry labels: a symmetric object's field gives symmetric points the same
feature). When it finds some, each kept pixel is paired for PnP-RANSAC with the copies of its best
match under them (all the turns of a discrete symmetry, ``symmetry_copies`` evenly spaced ones of a
continuous one; ``candidates`` is then unused) and RANSAC runs ``symmetry_iterations``, since most
pairs are outliers; re-matching chooses among the copies of each pixel's ``symmetry_pool`` best
matches, so the pixels of one image settle on one configuration; the silhouette correction
(step 6) runs with ``symmetry_silhouette_range`` and step 7 with ``symmetry_hypotheses``. Without a
symmetry nothing changes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
import torch

from nerffeat_lite.geometry.cameras import invert_pose
from nerffeat_lite.geometry.crops import SquareCrop, crop_image, crop_mask, square_crop_around_mask
from nerffeat_lite.inference.cloud_symmetry import (
    CloudSymmetry,
    SymmetrySearch,
    find_cloud_symmetry,
)
from nerffeat_lite.inference.mask_head import head_mask
from nerffeat_lite.inference.matching import best_matches
from nerffeat_lite.inference.pnp import PnPConfig, PnPResult, solve_pnp
from nerffeat_lite.inference.rematch import rematch_pose
from nerffeat_lite.inference.silhouette_depth import best_distance_scale, distance_factors
from nerffeat_lite.rendering.images import RenderedImage, render_image
from nerffeat_lite.stage1.train import UNIT_BOX, Stage1Model
from nerffeat_lite.stage2.evaluate import FeatureCloud
from nerffeat_lite.stage2.surface import SURFACE_QUANTILE
from nerffeat_lite.stage2.train import Stage2Model

__all__ = [
    "InferenceConfig",
    "PoseEstimator",
    "PosePrediction",
    "object_points",
]


@dataclass(frozen=True)
class InferenceConfig:
    """Inference settings.

    Attributes:
        cloud_spacing: cell side (normalised units) the feature cloud is thinned to; matching
            cost grows with the cloud's size.
        keep_fraction: fraction of the matches, best scores first, passed to PnP.
        max_matches: most crop pixels matched; a larger mask is subsampled evenly (every k-th
            masked pixel in raster order), which bounds the matching and PnP time.
        mask_refinements: with a predicted mask, how many times the crop is re-cut around the
            largest component of the crop's own mask head before matching (each costs one more
            crop pass). 2 until 2026-12-18, when the whole-image pass was the least reliable
            mask; with that day's channels-last gadget models (`benchmarks/inference_variants.py
            [--seed 1] --variant "mask_refinements=0" --variant "mask_refinements=1" --variant
            ""`, mask head, ADD clean / occluded, seeds 0 and 1): 0 refinements 0.95 / 0.65 and
            0.95 / 0.65, 1 refinement 0.95 / 0.65 and 0.97 / 0.70, 2 refinements 0.95 / 0.60
            and 0.88 / 0.75, at 18.5 / 20.1 / 24.1 ms per image (seed 0). A re-cut around the
            largest component of an occluded object's crop mask can drop the part beyond the
            occluder (seed 0's occluded views: mask IoU 0.71 from the whole image, 0.65 after
            two re-cuts). On the ring (seed 0) ADD-S was 0.85 / 0.15 with none and 0.80 / 0.10
            with two.
        mask_scale: resolution factor of the whole-image mask pass (the image is resized by it,
            the logits back to full size); below 1 the pass is cheaper, for images much larger
            than the training crops. On the 160 x 120 gadget images 0.5 lost poses (ADD 0.20 ->
            0.05, `benchmarks/inference.py --set mask_scale=0.5`), so the default is 1.
        candidates: cloud points paired with each kept pixel (1: the best match only, the
            paper's naive PnP; see the module docstring).
        candidate_separation: least distance between a pixel's candidates, as a fraction of
            the feature cloud's bounding-box diagonal (so the k are not one point's neighbours).
        rematch_pool: best cloud matches per pixel that the re-matching after PnP chooses among
            (`nerffeat_lite.inference.rematch`); 0 turns it off (the paper's pipeline). On the
            gadget
            (`benchmarks/inference_variants.py [--seed 1] --variant "rematch_pool=0" --variant ""`,
            40 clean / 20 occluded views, both solves in object space) ADD with the mask head's
            masks went, on four stage-2 models (seeds 0 and 1 before and after the 2026-12-18
            jitter change), 0.93 / 0.60 -> 0.97 / 0.70, 0.72 / 0.45 -> 0.70 / 0.50,
            0.95 / 0.70 -> 0.93 / 0.60 (notebook 04's) and 0.80 / 0.60 -> 0.82 / 0.55: a wash
            since both solves are in object space; 3.5-5 ms per image. Earlier, with
            Levenberg-Marquardt solves: a pool of 8 or of 32 with looser first rounds
            (8, 5, 3, 3 px) did worse than 16; paying for the step with one mask refinement fewer
            lost occluded views (0.40 -> 0.20).
        rematch_pixels: most kept pixels re-matched (evenly subsampled): the pool's top-k search
            is the step's cost.
        rematch_thresholds_px: the re-matching rounds' inlier thresholds, pixels.
        rematch_object_space: solve each re-matching round with SQPnP on the object-space error
            (`nerffeat_lite.inference.rematch`) instead of Levenberg-Marquardt on the reprojection
            error.
            Side by side (same command, ``--variant "pnp.refine_error='reprojection',
            rematch_object_space=False"`` for the reprojection solves in PnP and re-matching):
            ADD with the mask head's masks, the same four models, 0.93 / 0.40 -> 0.97 / 0.70,
            0.55 / 0.50 -> 0.70 / 0.50, 0.90 / 0.45 -> 0.93 / 0.60 and 0.65 / 0.70 ->
            0.82 / 0.55; the clean views' median depth error +5.2 -> +0.8, +9.2 -> +4.7,
            +4.8 -> +1.2 and +7.3 -> +3.4 mm. On the ring and the brick (2026-12-17 models)
            ADD-S fell 0.40 -> 0.28 and 0.07 -> 0.03: their mixed-configuration matches pull
            the object-space solve towards the camera.
        silhouette_range: largest relative change of the object's distance that the
            silhouette correction (`nerffeat_lite.inference.silhouette_depth`) may make to a PnP
            pose, in
            steps of about 1 %; 0 (the default) turns it off, as the paper's RGB pipeline. It
            needs an accurate mask: on the gadget (`benchmarks/inference.py --set
            silhouette_range=0.15`, 40 clean and 20 occluded views) ADD with the dataset's masks
            went 0.75 -> 0.88 on clean views but 0.60 -> 0.50 on occluded ones (the occluder's
            hole pulls the object away), and with the mask head's masks 0.75 -> 0.25 on clean
            views; it costs one NeRF render (31 ms per image on 2 AMD EPYC cores).
        margin: crop side over the mask box's longer side (as in training).
        depth_samples: samples per ray of the NeRF renders at the estimated pose (the silhouette
            correction, the RGB-D depth).
        symmetry: the search for a symmetry of the feature cloud
            (`nerffeat_lite.inference.cloud_symmetry.SymmetrySearch`; 1.3-2 s per estimator on 2 AMD
            EPYC cores); None turns it off (the paper's pipeline). It finds none on the gadget
            (whose results are then unchanged), the half turn of the brick and the ring's
            continuous symmetry (`benchmarks/cloud_symmetry.py`). Side by side on the ring
            (`benchmarks/inference_variants.py --object ring --variant "symmetry=None"
            --variant ""`, 40 clean views, 2026-12-18 models), ADD-S with the mask head's /
            the dataset's masks 0.28 / 0.47 -> 0.85 / 0.95 (0.72 / 0.85 without the
            silhouette correction), on seed 1's models (``--seed 1``) 0.35 / 0.38 ->
            0.75 / 0.72 (0.78 / 0.80 with 36 copies and 20000 iterations); on the brick,
            whose features are poor, 0.05 / 0.05 -> 0.03 / 0.03. Occluded views stay at
            0.05-0.10.
        symmetry_copies: copies of each kept pixel's best match paired with it for PnP under a
            continuous symmetry (evenly spaced turns, the identity first). Most pairs are
            outliers, and RANSAC must draw four consistent copies: on the ring, ADD-S (mask
            head / dataset masks) went 0.72 / 0.70 with 3000 iterations, 0.85 / 0.93 with 5000,
            0.85 / 0.95 with 10000 (~150 ms of PnP per image), 0.75 / 0.95 with 20000; 12 copies
            0.75 / 0.88, 36 copies 0.90 / 0.88 (290 ms), 36 with 20000 iterations 0.93 / 0.93
            (460 ms): the draws decide within about +-0.1, so the defaults are a middle
            setting, not a tuned optimum. Pairing fewer pixels to afford 20000 iterations did
            worse: 160 or 120 evenly spread ones (36 copies) 0.82 / 0.78 and 0.57 / 0.62, the
            120 best-scoring ones 0.03 / 0.00 (they cluster on one part of the ring).
        symmetry_iterations: PnP-RANSAC iterations when a symmetry was found.
        symmetry_pool: best matches per pixel whose copies under a found symmetry make its
            re-matching pool (instead of ``rematch_pool`` matches); on the ring 1, 2 and 4 gave
            ADD-S 0.65, 0.70 and 0.70 with the mask head's masks (before the silhouette
            correction was added here).
        symmetry_silhouette_range: ``silhouette_range`` when a symmetry was found. A symmetric
            object's matches constrain its distance weakly (the ring's failures were placed
            12-48 mm off), its silhouette does: on the ring 0 -> 0.15 gave ADD-S 0.72 / 0.85 ->
            0.85 / 0.95, 0.3 the same as 0.15.
        hypotheses: RANSAC runs (seeds ``pnp.seed``, ``pnp.seed + 1``, ...), each re-matched and
            silhouette-corrected, of which the pose whose NeRF silhouette (above 0.5) has the
            largest IoU with the crop's mask is kept (ties: the lowest seed); 1 (the default)
            runs PnP once, as the paper. Above 1 it needs ``pnp.method="usac_magsac"``, whose
            draws `nerffeat_lite.inference.pnp.PnPConfig.seed` seeds. Each further run costs its
            PnP,
            re-matching and silhouette correction plus one NeRF render.
        symmetry_hypotheses: ``hypotheses`` when a symmetry was found. On the cached 7200-step
            seed-0 models (the brick's trained by `benchmarks/stage2.py --object brick --seed 0
            --set steps=7200`; `benchmarks/inference_variants.py --object O --set steps=7200
            --variant "" --variant "symmetry_hypotheses=4" --variant "symmetry_hypotheses=8"`,
            40 clean views, ADD-S with the mask head's / the dataset's masks): the ring
            0.78 / 0.88 with 1, **0.90 / 0.90** with 4 (0.91 s per image against 0.18 s), 0.90 /
            0.90 with 8 (1.6 s); the brick 0.80 / 0.85 with 1, 0.82 / 0.90 with 4 (0.23 s against
            0.06 s). The ring's seed-1 model (``--seed 1``, trained by `benchmarks/stage2.py
            --object ring --seed 1 --set steps=7200`): 0.85 / 0.75 with 1, 0.90 / 0.88 with 4;
            the brick's seed-1 model: 0.80 / 0.72 with 1, 0.90 / 0.80 with 4. The brick trained
            in notebook 05's worker (same settings, not bit-identical): 0.78 / 0.80 with 1,
            0.88 / 0.88 with 4.
            On the ring's views that 4 hypotheses still miss, every seed's pose has a
            silhouette IoU near 0.5: RANSAC finds the same wrong pose each time.
        pnp: PnP-RANSAC settings.
    """

    cloud_spacing: float = 0.03
    keep_fraction: float = 0.8
    max_matches: int = 400
    mask_refinements: int = 1
    mask_scale: float = 1.0
    candidates: int = 1
    candidate_separation: float = 0.1
    rematch_pool: int = 16
    rematch_pixels: int = 160
    rematch_thresholds_px: tuple[float, ...] = (3.0, 3.0, 3.0)
    rematch_object_space: bool = True
    silhouette_range: float = 0.0
    margin: float = 1.2
    depth_samples: int = 64
    symmetry: SymmetrySearch | None = field(default_factory=SymmetrySearch)
    symmetry_copies: int = 24
    symmetry_iterations: int = 10000
    symmetry_pool: int = 2
    symmetry_silhouette_range: float = 0.15
    hypotheses: int = 1
    symmetry_hypotheses: int = 4
    pnp: PnPConfig = field(default_factory=PnPConfig)

    def __post_init__(self) -> None:
        if not self.cloud_spacing > 0:
            raise ValueError(f"cloud_spacing must be positive, got {self.cloud_spacing}")
        if not 0.0 < self.keep_fraction <= 1.0:
            raise ValueError(f"keep_fraction must be in (0, 1], got {self.keep_fraction}")
        if self.max_matches < 4:
            raise ValueError(f"max_matches must be at least 4 (PnP), got {self.max_matches}")
        if self.mask_refinements < 0:
            raise ValueError(f"mask_refinements must be >= 0, got {self.mask_refinements}")
        if self.candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {self.candidates}")
        if self.rematch_pool < 0 or self.rematch_pixels < 4:
            raise ValueError(
                f"rematch_pool must be >= 0 and rematch_pixels >= 4, got {self.rematch_pool} "
                f"and {self.rematch_pixels}"
            )
        if not all(math.isfinite(t) and t > 0 for t in self.rematch_thresholds_px):
            raise ValueError(
                f"rematch_thresholds_px must be finite and positive, got "
                f"{self.rematch_thresholds_px}"
            )
        if not isinstance(self.rematch_object_space, bool):
            raise ValueError(
                f"rematch_object_space must be a bool, got {self.rematch_object_space!r}"
            )
        if not 0.0 <= self.candidate_separation < 1.0:
            raise ValueError(
                f"candidate_separation must be in [0, 1), got {self.candidate_separation}"
            )
        for name in ("silhouette_range", "symmetry_silhouette_range"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if not 0.0 < self.mask_scale <= 1.0:
            raise ValueError(f"mask_scale must be in (0, 1], got {self.mask_scale}")
        if self.symmetry is not None and not isinstance(self.symmetry, SymmetrySearch):
            raise ValueError(f"symmetry must be a SymmetrySearch or None, got {self.symmetry!r}")
        if self.hypotheses < 1 or self.symmetry_hypotheses < 1:
            raise ValueError(
                f"hypotheses and symmetry_hypotheses must be >= 1, got {self.hypotheses} and "
                f"{self.symmetry_hypotheses}"
            )
        if max(self.hypotheses, self.symmetry_hypotheses) > 1 and self.pnp.method != "usac_magsac":
            raise ValueError(
                "hypotheses and symmetry_hypotheses above 1 need the seeded RANSAC, pnp.method "
                f"'usac_magsac', got {self.pnp.method!r} (set both to 1 for it)"
            )
        if self.symmetry_copies < 2 or self.symmetry_iterations < 1 or self.symmetry_pool < 1:
            raise ValueError(
                f"symmetry_copies must be >= 2, symmetry_iterations and symmetry_pool >= 1, got "
                f"{self.symmetry_copies}, {self.symmetry_iterations} and {self.symmetry_pool}"
            )


@dataclass
class PosePrediction:
    """The result for one image.

    Attributes:
        success: whether PnP found a pose with enough inliers.
        pose: ``(4, 4)`` object-to-camera pose (mm); NaN when no pose was found.
        score: the PnP inlier count (0 on failure).
        crop: the crop the CNN saw (None when no mask was found).
        mask: ``(H, W)`` bool mask the crop was cut around.
        pixels: ``(M, 2)`` matched crop pixels ``(u, v)``; points: ``(M, 3)`` their cloud points
            (object frame, mm); inliers: indices into them. With ``candidates`` > 1 a pixel
            appears once per candidate.
        depth_shift_mm: the RGB-D z correction applied (0 without depth).
        seconds: time per step (``mask``, ``cnn``, ``matching``, ``pnp``, ``rematch``,
            ``silhouette``, ``hypotheses``, ``depth``, ``total``); with several hypotheses
            ``pnp``, ``rematch`` and ``silhouette`` add up their runs and ``hypotheses`` is the
            renders that compare them.
        crop_mask: ``(size, size)`` bool, the crop pixels taken as the object (the matched pixels
            are drawn from them, the RGB-D correction reads the sensor depth there); None when no
            crop was made.
        best_pairs: ``(K,)`` int64 indices of the pairs that hold each kept pixel's best match
            (with several pairs per pixel: ``candidates`` > 1 or a symmetry's copies); None when
            every pair is one.
    """

    success: bool
    pose: np.ndarray
    score: float
    crop: SquareCrop | None
    mask: np.ndarray
    pixels: np.ndarray
    points: np.ndarray
    inliers: np.ndarray
    depth_shift_mm: float
    seconds: dict[str, float]
    crop_mask: np.ndarray | None = None
    best_pairs: np.ndarray | None = None

    def best_matches_only(self) -> PosePrediction:
        """This prediction with only each kept pixel's best match in ``pixels`` and ``points``
        (what the CNN matched, before PnP's extra pairs); ``inliers`` emptied when pairs were
        dropped (they index the pairs)."""
        if self.best_pairs is None:
            return self
        return dataclasses.replace(
            self,
            pixels=self.pixels[self.best_pairs],
            points=self.points[self.best_pairs],
            inliers=np.zeros(0, dtype=np.int64),
            best_pairs=None,
        )


def object_points(stage1: Stage1Model, normalised: torch.Tensor) -> np.ndarray:
    """``(N, 3)`` points of the NeRF's normalised frame -> ``(N, 3)`` dataset object frame (mm).

    Normalised -> anchor camera frame by the estimated bounds, then -> object frame by the anchor's
    label: ``x_obj = T_0^-1 x_anchor``."""
    anchor_points = torch.as_tensor(stage1.bounds.from_normalised(normalised.detach().double()))
    object_from_anchor = invert_pose(stage1.anchor[None].double())[0]
    return (anchor_points @ object_from_anchor[:3, :3].T + object_from_anchor[:3, 3]).numpy()


def _uncrop_mask(mask_in_crop: np.ndarray, crop: SquareCrop, shape: tuple[int, int]) -> np.ndarray:
    """A ``(size, size)`` crop mask resampled back onto the ``(H, W)`` source image (nearest)."""
    return cv2.warpAffine(
        mask_in_crop.astype(np.uint8),
        crop.matrix[:2],
        (shape[1], shape[0]),
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
    ).astype(bool)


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
        self._candidate_separation_mm = self.config.candidate_separation * np.linalg.norm(extent)
        if self.config.symmetry is not None and len(self.cloud_points) >= 8:
            self.symmetry = find_cloud_symmetry(
                self.cloud_points, self.cloud_features.numpy(), self.config.symmetry
            )
        model.cnn.eval()

    @property
    def symmetric(self) -> bool:
        """Whether a symmetry of the cloud was found (and is used)."""
        return self.symmetry is not None and self.symmetry.found

    @property
    def silhouette_range(self) -> float:
        """The silhouette correction's range in use: ``config.symmetry_silhouette_range`` when
        a symmetry was found, else ``config.silhouette_range``."""
        if self.symmetric:
            return self.config.symmetry_silhouette_range
        return self.config.silhouette_range

    @property
    def hypotheses(self) -> int:
        """RANSAC runs per image in use: ``config.symmetry_hypotheses`` when a symmetry was
        found, else ``config.hypotheses``."""
        return self.config.symmetry_hypotheses if self.symmetric else self.config.hypotheses

    @torch.no_grad()
    def _cnn(self, image: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """U-Net on an ``(H, W, 3)`` float image: ``features (H, W, F)``, ``logits (H, W)``."""
        tensor = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))
        features, logits = self.model.cnn(tensor.permute(2, 0, 1)[None])
        return features[0].permute(1, 2, 0), logits[0]

    @torch.no_grad()
    def _mask_logits(self, image: np.ndarray) -> torch.Tensor:
        """``(H, W)`` mask logits of the U-Net on an ``(H, W, 3)`` float image, the same as
        `_cnn`'s; only the mask channel is upsampled (the passes that only cut crops need no
        features)."""
        tensor = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))
        outputs = self.model.cnn.strided_outputs(tensor.permute(2, 0, 1)[None])
        return self.model.cnn.upsampled(outputs[:, -1:], *image.shape[:2])[0, 0]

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
        seconds: dict[str, float] = {}
        start = clock = time.perf_counter()
        image = rgb.astype(np.float32) / 255.0
        predicted = mask is None
        mask = self._predicted_mask(image) if predicted else mask.astype(bool)
        seconds["mask"], clock = time.perf_counter() - clock, time.perf_counter()
        empty = np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        if not mask.any():
            return self._failure(mask, None, empty, seconds, start)
        crop = square_crop_around_mask(mask, self.crop_size, self.config.margin)
        for _ in range(self.config.mask_refinements if predicted else 0):
            logits = self._mask_logits(crop_image(image, crop))
            refined = _uncrop_mask(head_mask(logits.numpy()), crop, mask.shape)
            if not refined.any():  # no object in the crop, or only past the image's border
                break
            mask = refined
            crop = square_crop_around_mask(mask, self.crop_size, self.config.margin)
        features, logits = self._cnn(crop_image(image, crop))
        # A given mask is used as is; a predicted one is refined by the mask head on the crop.
        pixels_mask = torch.from_numpy(crop_mask(mask, crop))
        if predicted:
            pixels_mask = pixels_mask & (logits > 0)
        seconds["cnn"], clock = time.perf_counter() - clock, time.perf_counter()
        rows, cols = torch.nonzero(pixels_mask, as_tuple=True)
        if len(rows) > self.config.max_matches:
            every = torch.linspace(0, len(rows) - 1, self.config.max_matches).round().long()
            rows, cols = rows[every], cols[every]
        scores, points = self.correspondences(features[rows, cols], logits[rows, cols])
        keep = torch.argsort(scores, descending=True)[
            : max(1, int(len(scores) * self.config.keep_fraction))
        ]
        pixels = torch.stack([cols, rows], dim=-1)[keep].double().numpy()
        points = points[keep.numpy()]
        kept_pixels, kept_features = pixels, features[rows, cols][keep]
        pnp, best_pairs = self.config.pnp, None
        if self.symmetric or self.config.candidates > 1:
            if self.symmetric:
                pairs, points = self.symmetric_candidates(points)
                pnp = dataclasses.replace(pnp, iterations=self.config.symmetry_iterations)
            else:
                pairs, points = self.candidate_points(kept_features)
            pixels = pixels[pairs]
            best_pairs = np.unique(pairs, return_index=True)[1]  # each pixel's pairs: best first
        seconds["matching"], clock = time.perf_counter() - clock, time.perf_counter()
        K_crop = crop.intrinsics(K)
        crop_pixels = pixels_mask.numpy()
        seconds.update(pnp=0.0, rematch=0.0, silhouette=0.0, hypotheses=0.0)
        solved = []  # (PnP result, final pose or None) per RANSAC seed
        for offset in range(self.hypotheses):
            seeded = dataclasses.replace(pnp, seed=pnp.seed + offset)
            solved.append(
                self._solved_pose(
                    (points, pixels),
                    (kept_pixels, kept_features),
                    crop,
                    K_crop,
                    crop_pixels,
                    seeded,
                    seconds,
                )
            )
        found = [(result, pose) for result, pose in solved if pose is not None]
        if not found:
            result = solved[0][0]
            failure = self._failure(mask, crop, (pixels, points, result.inliers), seconds, start)
            return dataclasses.replace(failure, best_pairs=best_pairs)
        result, pose = found[0]
        if len(found) > 1:
            clock = time.perf_counter()
            overlaps = [self.silhouette_iou(p, crop, K_crop, crop_pixels) for _, p in found]
            result, pose = found[int(np.argmax(overlaps))]
            seconds["hypotheses"] = time.perf_counter() - clock
        seconds["depth"] = 0.0
        seconds["total"] = time.perf_counter() - start
        prediction = PosePrediction(
            True,
            pose,
            float(len(result.inliers)),
            crop,
            mask,
            pixels,
            points,
            result.inliers,
            0.0,
            seconds,
            crop_pixels,
            best_pairs,
        )
        return prediction if depth_mm is None else self.depth_corrected(prediction, K, depth_mm)

    def _solved_pose(
        self,
        matches: tuple[np.ndarray, np.ndarray],
        kept: tuple[np.ndarray, torch.Tensor],
        crop: SquareCrop,
        K_crop: np.ndarray,
        crop_pixels: np.ndarray,
        pnp: PnPConfig,
        seconds: dict[str, float],
    ) -> tuple[PnPResult, np.ndarray | None]:
        """One hypothesis: PnP-RANSAC on the ``matches`` (points, pixels) with ``pnp``, then
        re-matching of the ``kept`` (pixels, features) and the silhouette correction against the
        ``(size, size)`` bool ``crop_pixels``; returns ``(PnPResult, pose or None)`` and adds the
        steps' times to ``seconds``."""
        clock = time.perf_counter()
        result: PnPResult = solve_pnp(*matches, K_crop, pnp)
        seconds["pnp"] += time.perf_counter() - clock
        if not result.success:
            return result, None
        pose, clock = result.pose.copy(), time.perf_counter()
        if self.config.rematch_pool > 0:
            pose = self.rematched(pose, *kept, K_crop)
        seconds["rematch"] += time.perf_counter() - clock
        clock = time.perf_counter()
        if self.silhouette_range > 0:
            pose = self.silhouette_corrected(pose, crop, K_crop, crop_pixels)
        seconds["silhouette"] += time.perf_counter() - clock
        return result, pose

    def silhouette_iou(
        self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, mask: np.ndarray
    ) -> float:
        """IoU of the NeRF's silhouette (opacity above 0.5) rendered at ``pose`` over the
        ``crop`` with the ``(size, size)`` bool ``mask``; 0 for a pose behind the camera."""
        if pose[2, 3] <= 0:
            return 0.0
        silhouette = self._render(pose, crop, K_crop).silhouette.numpy() > 0.5
        union = np.count_nonzero(silhouette | mask)
        return float(np.count_nonzero(silhouette & mask) / union) if union else 0.0

    def depth_corrected(
        self, prediction: PosePrediction, K: np.ndarray, depth_mm: np.ndarray
    ) -> PosePrediction:
        """The RGB-D variant of an RGB prediction (what `predict` returns given ``depth_mm``).

        The NeRF's depth is rendered at the estimated pose over the prediction's crop, and the
        translation shifted along the camera's z axis by the median of sensor minus rendered depth
        over the crop mask's pixels where both are known. A failed prediction is returned as is.

        Args:
            prediction: a `predict` result on the image (without depth).
            K: ``(3, 3)`` intrinsics of the image.
            depth_mm: ``(H, W)`` sensor depth in mm (0 = unknown).

        Returns:
            The prediction with the corrected pose, ``depth_shift_mm`` and ``seconds["depth"]``.
        """
        if depth_mm.shape != prediction.mask.shape:
            raise ValueError(
                f"depth_mm must have shape {prediction.mask.shape}, got {depth_mm.shape}"
            )
        if not prediction.success:
            return prediction
        clock = time.perf_counter()
        crop = prediction.crop
        sensor = crop_image(depth_mm, crop, nearest=True) * prediction.crop_mask
        shift = self._depth_shift(prediction.pose, crop, crop.intrinsics(K), sensor)
        pose = prediction.pose.copy()
        pose[2, 3] += shift
        spent = time.perf_counter() - clock
        seconds = {**prediction.seconds, "depth": spent}
        seconds["total"] = prediction.seconds["total"] + spent
        return dataclasses.replace(prediction, pose=pose, depth_shift_mm=shift, seconds=seconds)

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
        """Each pixel's ``config.candidates`` best-matching cloud points, at least
        ``candidate_separation`` (of the cloud's bounding-box diagonal) from each other.

        Greedy over each pixel's best ``4 * candidates`` matches, best first: a match is taken
        when it is far enough from those already taken, so a pixel may get fewer.

        Args:
            features: ``(M, F)`` CNN features of the kept pixels.

        Returns:
            ``(P,)`` int64 pixel index of each pair (into ``features``; the pixel's best match
            first) and ``(P, 3)`` the paired object-frame points (mm), ``M <= P <= M * k``.
        """
        k, cloud = self.config.candidates, torch.from_numpy(self.cloud_points)
        if len(features) == 0 or len(cloud) == 0:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        pool = min(4 * k, len(cloud))
        order = (features @ self._cloud_features_t).topk(pool, dim=1).indices  # (M, pool)
        separation = self._candidate_separation_mm
        taken = torch.zeros(order.shape, dtype=torch.bool)
        taken[:, 0] = True
        located = cloud[order]  # (M, pool, 3)
        for j in range(1, pool):
            count = taken.sum(dim=1)
            near = (located[:, :j] - located[:, j : j + 1]).norm(dim=-1) < separation
            taken[:, j] = (count < k) & ~(near & taken[:, :j]).any(dim=1)
        pixel, slot = torch.nonzero(taken, as_tuple=True)  # row-major: each pixel's best first
        return pixel.numpy(), self.cloud_points[order[pixel, slot].numpy()]

    def symmetric_candidates(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each pixel's best match and its copies under the cloud's symmetry (`symmetric`
        must hold): all the turns of a discrete one, ``config.symmetry_copies`` evenly spaced
        turns of a continuous one.

        Args:
            points: ``(M, 3)`` the kept pixels' best matches (object frame, mm).

        Returns:
            ``(M * S,)`` int64 pixel index of each pair (each pixel's S pairs together, the
            match itself first) and ``(M * S, 3)`` the paired points (mm).
        """
        turns = self.symmetry.turns_deg
        if self.symmetry.continuous:
            every = np.linspace(0, len(turns), self.config.symmetry_copies, endpoint=False)
            turns = turns[every.astype(np.int64)]
        copies = dataclasses.replace(self.symmetry, turns_deg=turns).copies(points)
        return np.repeat(np.arange(len(points)), len(turns)), copies.reshape(-1, 3)

    def match_pool(self, features: torch.Tensor, k: int) -> np.ndarray:
        """``(M, k, 3)`` each pixel's ``k`` best-matching cloud points (object frame, mm), best
        first (fewer when the cloud is smaller). With a symmetry of the cloud (`symmetric`), the
        copies of each pixel's best ``config.symmetry_pool`` matches under its S turns instead:
        ``(M, S * symmetry_pool, 3)``, each match's copies together.

        Args:
            features: ``(M, F)`` CNN features of the pixels.
            k: matches per pixel (unused with a symmetry).
        """
        if self.symmetric:
            k = self.config.symmetry_pool
        k = min(k, len(self.cloud_points))
        if len(features) == 0 or k == 0:
            return np.zeros((len(features), 0, 3))
        best = (features.float() @ self._cloud_features_t).topk(k, dim=1).indices
        pool = self.cloud_points[best.numpy()]
        return self.symmetry.copies(pool).reshape(len(pool), -1, 3) if self.symmetric else pool

    def rematched(
        self, pose: np.ndarray, pixels: np.ndarray, features: torch.Tensor, K_crop: np.ndarray
    ) -> np.ndarray:
        """The pose after re-matching (`nerffeat_lite.inference.rematch`; what `predict` applies
        when
        ``config.rematch_pool`` > 0).

        Args:
            pose: ``(4, 4)`` object-to-camera pose (mm), PnP's.
            pixels: ``(M, 2)`` the kept crop pixels ``(u, v)``; features: ``(M, F)`` theirs.
            K_crop: ``(3, 3)`` the crop's intrinsics.

        Returns:
            ``(4, 4)`` the refined pose (the given one when too few pixels agree with it).
        """
        if len(pixels) > self.config.rematch_pixels:
            every = np.linspace(0, len(pixels) - 1, self.config.rematch_pixels).round()
            every = every.astype(np.int64)
            pixels, features = pixels[every], features[torch.from_numpy(every)]
        pool = self.match_pool(features, self.config.rematch_pool)
        if pool.shape[1] == 0:
            return pose
        return rematch_pose(
            pose,
            pixels,
            pool,
            K_crop,
            self.config.rematch_thresholds_px,
            self.config.pnp.min_inliers,
            self.config.rematch_object_space,
        ).pose

    def _failure(self, mask, crop, matches, seconds, start) -> PosePrediction:
        seconds["total"] = time.perf_counter() - start
        pixels, points, inliers = matches
        return PosePrediction(
            False, np.full((4, 4), np.nan), 0.0, crop, mask, pixels, points, inliers, 0.0, seconds
        )

    @torch.no_grad()
    def _render(self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray) -> RenderedImage:
        """The NeRF rendered over the ``crop`` (intrinsics ``K_crop``) with the object at the
        ``(4, 4)`` object-to-camera ``pose`` (mm); depth in normalised units, at the surface
        point's weight fraction (`nerffeat_lite.stage2.surface.SURFACE_QUANTILE`), as the
        cloud's."""
        stage1 = self.model.stage1
        anchor_to_camera = torch.as_tensor(pose) @ invert_pose(stage1.anchor[None].double())[0]
        normalised = torch.as_tensor(stage1.bounds.normalise_pose(anchor_to_camera[None].numpy()))
        return render_image(
            stage1.renderable,
            torch.as_tensor(K_crop).float(),
            normalised[0].float(),
            crop.size,
            crop.size,
            *UNIT_BOX,
            n_samples=self.config.depth_samples,
            depth_quantile=SURFACE_QUANTILE,
        )

    def silhouette_corrected(
        self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, mask: np.ndarray
    ) -> np.ndarray:
        """The pose moved along the ray through the object's origin to where the NeRF's
        silhouette fits the mask best (`nerffeat_lite.inference.silhouette_depth`), within
        `silhouette_range` of its distance; what `predict` applies when that is > 0.

        Args:
            pose: ``(4, 4)`` object-to-camera pose (mm), e.g. PnP's.
            crop: the crop the mask is in.
            K_crop: ``(3, 3)`` the crop's intrinsics.
            mask: ``(size, size)`` bool object pixels of the crop.

        Returns:
            ``(4, 4)`` the pose with its translation scaled (a copy; the pose itself when the
            object is not in front of the camera).
        """
        if pose[2, 3] <= 0:  # behind the camera: nothing to compare
            return pose
        silhouette = self._render(pose, crop, K_crop).silhouette.numpy()
        centre = K_crop @ pose[:3, 3]
        scale, _ = best_distance_scale(
            silhouette,
            mask,
            (centre[0] / centre[2], centre[1] / centre[2]),
            distance_factors(self.silhouette_range),
        )
        corrected = pose.copy()
        corrected[:3, 3] *= scale
        return corrected

    @torch.no_grad()
    def _depth_shift(
        self, pose: np.ndarray, crop: SquareCrop, K_crop: np.ndarray, sensor: np.ndarray
    ) -> float:
        """Median of sensor minus rendered NeRF depth (mm) where both are known, else 0.

        ``sensor`` is the crop's depth (mm), zeroed outside the object's mask so that occluders
        do not pull the median."""
        render = self._render(pose, crop, K_crop)
        rendered = render.depth.numpy() * self.model.stage1.bounds.scale
        both = (render.silhouette.numpy() > 0.5) & (sensor > 0)
        return float(np.median(sensor[both] - rendered[both])) if both.any() else 0.0
