"""What the pose estimator returns for one image: the pose and what led to it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from nerffeat_lite.geometry.crops import SquareCrop

__all__ = ["PosePrediction"]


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
