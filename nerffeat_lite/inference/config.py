"""Inference settings: matching, PnP, re-matching, the silhouette checks and symmetric objects.

Each measured default is explained, with the comparison behind it, in ``docs/decisions.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from nerffeat_lite.inference.cloud_symmetry import SymmetrySearch
from nerffeat_lite.inference.pnp import PnPConfig

__all__ = ["InferenceConfig", "MatchingConfig", "RematchConfig", "SymmetryConfig"]


@dataclass(frozen=True)
class MatchingConfig:
    """Which crop pixels are matched to the feature cloud, and how many pairs PnP sees.

    Attributes:
        max_matches: most crop pixels matched (default 400); a larger mask is subsampled evenly
            (every k-th masked pixel in raster order), which bounds matching and PnP time.
        keep_fraction: fraction of the matches, best scores first, passed to PnP (default 0.8,
            as the paper's code).
        candidates: cloud points paired with each kept pixel (default 1: the best match only,
            the paper's PnP); k > 1 pairs the k best matches that lie apart.
        candidate_separation: least distance between a pixel's candidates, as a fraction of
            the cloud's bounding-box diagonal (default 0.1).
    """

    max_matches: int = 400
    keep_fraction: float = 0.8
    candidates: int = 1
    candidate_separation: float = 0.1

    def __post_init__(self) -> None:
        if self.max_matches < 4:
            raise ValueError(
                f"MatchingConfig.max_matches must be at least 4 (PnP), got {self.max_matches}"
            )
        if not 0.0 < self.keep_fraction <= 1.0:
            raise ValueError(
                f"MatchingConfig.keep_fraction must be in (0, 1], got {self.keep_fraction}"
            )
        if self.candidates < 1:
            raise ValueError(f"MatchingConfig.candidates must be >= 1, got {self.candidates}")
        if not 0.0 <= self.candidate_separation < 1.0:
            raise ValueError(
                "MatchingConfig.candidate_separation must be in [0, 1), got "
                f"{self.candidate_separation}"
            )


@dataclass(frozen=True)
class RematchConfig:
    """Re-matching after PnP (`nerffeat_lite.inference.rematch`; an addition to the paper).

    Attributes:
        pool: best cloud matches per pixel that a pixel re-chooses among (default 16); 0 turns
            re-matching off (the paper's pipeline).
        pixels: most kept pixels re-matched, evenly subsampled (default 160): the pool's top-k
            search is the step's cost.
        thresholds_px: the rounds' inlier thresholds in pixels (default three rounds of 3 px).
        object_space: solve each round with SQPnP on the object-space error (default True)
            instead of Levenberg-Marquardt on the reprojection error.
    """

    pool: int = 16
    pixels: int = 160
    thresholds_px: tuple[float, ...] = (3.0, 3.0, 3.0)
    object_space: bool = True

    def __post_init__(self) -> None:
        if self.pool < 0 or self.pixels < 4:
            raise ValueError(
                f"RematchConfig.pool must be >= 0 and RematchConfig.pixels >= 4, got {self.pool} "
                f"and {self.pixels}"
            )
        if not all(math.isfinite(t) and t > 0 for t in self.thresholds_px):
            raise ValueError(
                f"RematchConfig.thresholds_px must be finite and positive, got {self.thresholds_px}"
            )
        if not isinstance(self.object_space, bool):
            raise ValueError(
                f"RematchConfig.object_space must be a bool, got {self.object_space!r}"
            )


@dataclass(frozen=True)
class SymmetryConfig:
    """A symmetry found in the feature cloud, and the settings used when one is found.

    The search needs no symmetry labels: a symmetric object's field gives symmetric points the
    same feature. When it finds rotations, each kept pixel is paired with the copies of its best
    match under them, and the fields below replace the plain settings (see `resolved`).

    Attributes:
        search: how the cloud is searched (`SymmetrySearch`); None turns the search off (the
            paper's pipeline).
        copies: copies of a pixel's best match paired with it under a continuous symmetry
            (evenly spaced turns, the identity first; default 24).
        pnp_iterations: PnP-RANSAC iterations (default 10000: most pairs are outliers).
        rematch_pool: best matches per pixel whose copies make its re-matching pool (default 2).
        silhouette_range: the silhouette correction's range (default 0.15: a symmetric
            object's matches constrain its distance weakly, its silhouette does).
        hypotheses: RANSAC runs judged by the NeRF's silhouette (default 4).
    """

    search: SymmetrySearch | None = field(default_factory=SymmetrySearch)
    copies: int = 24
    pnp_iterations: int = 10000
    rematch_pool: int = 2
    silhouette_range: float = 0.15
    hypotheses: int = 4

    def __post_init__(self) -> None:
        if self.search is not None and not isinstance(self.search, SymmetrySearch):
            raise ValueError(
                f"SymmetryConfig.search must be a SymmetrySearch or None, got {self.search!r}"
            )
        if self.copies < 2 or self.pnp_iterations < 1 or self.rematch_pool < 1:
            raise ValueError(
                "SymmetryConfig.copies must be >= 2, SymmetryConfig.pnp_iterations and "
                f"SymmetryConfig.rematch_pool >= 1, got {self.copies}, {self.pnp_iterations} "
                f"and {self.rematch_pool}"
            )


@dataclass(frozen=True)
class InferenceConfig:
    """Inference settings (`nerffeat_lite.inference.estimator.PoseEstimator`).

    Attributes:
        cloud_spacing: cell side (normalised units) the feature cloud is thinned to (default
            0.03); matching cost grows with the cloud's size.
        margin: crop side over the mask box's longer side (default 1.2, as in training).
        mask_refinements: with a predicted mask, how often the crop is re-cut around the crop's
            own mask head before matching (default 1).
        mask_scale: resolution factor of the whole-image mask pass (default 1; below 1 is
            cheaper for images much larger than the training crops).
        depth_samples: samples per ray of the NeRF renders at an estimated pose (default 64).
        silhouette_range: largest relative change of the object's distance the silhouette
            correction (`nerffeat_lite.inference.silhouette_depth`) may make (default 0: off,
            as the paper; it needs an accurate mask).
        hypotheses: RANSAC runs (seeds ``pnp.seed``, ``pnp.seed + 1``, ...) of which the pose
            whose NeRF silhouette fits the crop's mask best is kept (default 1, as the paper).
        matching: `MatchingConfig`. rematch: `RematchConfig`. pnp: `PnPConfig`.
        symmetry: `SymmetryConfig`: the search, and the settings for a symmetric cloud.
    """

    cloud_spacing: float = 0.03
    margin: float = 1.2
    mask_refinements: int = 1
    mask_scale: float = 1.0
    depth_samples: int = 64
    silhouette_range: float = 0.0
    hypotheses: int = 1
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    rematch: RematchConfig = field(default_factory=RematchConfig)
    pnp: PnPConfig = field(default_factory=PnPConfig)
    symmetry: SymmetryConfig = field(default_factory=SymmetryConfig)

    def __post_init__(self) -> None:
        if not self.cloud_spacing > 0:
            raise ValueError(f"cloud_spacing must be positive, got {self.cloud_spacing}")
        if self.mask_refinements < 0:
            raise ValueError(f"mask_refinements must be >= 0, got {self.mask_refinements}")
        if not 0.0 < self.mask_scale <= 1.0:
            raise ValueError(f"mask_scale must be in (0, 1], got {self.mask_scale}")
        for name, value in (
            ("silhouette_range", self.silhouette_range),
            ("symmetry.silhouette_range", self.symmetry.silhouette_range),
        ):
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {value}")
        if self.hypotheses < 1 or self.symmetry.hypotheses < 1:
            raise ValueError(
                f"hypotheses and symmetry.hypotheses must be >= 1, got {self.hypotheses} and "
                f"{self.symmetry.hypotheses}"
            )
        if max(self.hypotheses, self.symmetry.hypotheses) > 1 and self.pnp.method != "usac_magsac":
            raise ValueError(
                "hypotheses and symmetry.hypotheses above 1 need the seeded RANSAC, pnp.method "
                f"'usac_magsac', got {self.pnp.method!r} (set both to 1 for it)"
            )

    def resolved(self, symmetric: bool) -> InferenceConfig:
        """The settings in use: these, or, when the cloud has a symmetry, these with the
        `SymmetryConfig`'s PnP iterations, re-matching pool (if re-matching is on), silhouette
        range and hypotheses."""
        if not symmetric:
            return self
        symmetry = self.symmetry
        return dataclasses.replace(
            self,
            silhouette_range=symmetry.silhouette_range,
            hypotheses=symmetry.hypotheses,
            rematch=dataclasses.replace(
                self.rematch, pool=symmetry.rematch_pool if self.rematch.pool > 0 else 0
            ),
            pnp=dataclasses.replace(self.pnp, iterations=symmetry.pnp_iterations),
        )
