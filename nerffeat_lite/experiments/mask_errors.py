"""Segmentation errors on purpose: eroded, dilated and holed masks for the mask ablation.

The paper trains on Segment Anything masks that sometimes miss parts of the object or close its
holes. These functions degrade ground-truth masks the ways a segmenter errs, so the ablation can
measure what such errors cost:

- ``eroded``: the mask shrunk by ``radius`` pixels (a segmenter that misses the rim);
- ``dilated``: grown by ``radius`` pixels (it bleeds into the background, closes thin gaps);
- ``holes``: discs of ``radius`` pixels cut out at random mask pixels until ``hole_fraction`` of
  the mask is gone (it misses textured or dark patches inside the object).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["MASK_ERRORS", "degrade_mask"]

MASK_ERRORS = ("eroded", "dilated", "holes")


def _disc(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def degrade_mask(
    mask: np.ndarray,
    kind: str,
    radius: int = 2,
    hole_fraction: float = 0.15,
    seed: int = 0,
) -> np.ndarray:
    """One mask with a segmentation error.

    Args:
        mask: ``(H, W)`` bool mask.
        kind: one of `MASK_ERRORS`.
        radius: erosion / dilation radius, or hole radius, in pixels (>= 1).
        hole_fraction: for ``holes``, the fraction of the mask's pixels to remove, in (0, 1).
        seed: seed of the hole positions.

    Returns:
        ``(H, W)`` bool mask. ``eroded`` and ``holes`` are subsets of ``mask``, ``dilated`` a
        superset; an erosion that would remove everything keeps the single most interior pixel.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"mask must be an (H, W) bool array, got {mask.shape} {mask.dtype}")
    if kind not in MASK_ERRORS:
        raise ValueError(f"unknown mask error {kind!r}; expected one of {', '.join(MASK_ERRORS)}")
    if radius < 1:
        raise ValueError(f"radius must be >= 1 pixel, got {radius}")
    if not 0.0 < hole_fraction < 1.0:
        raise ValueError(f"hole_fraction must be in (0, 1), got {hole_fraction}")
    image = mask.astype(np.uint8)
    if kind == "dilated":
        return cv2.dilate(image, _disc(radius)).astype(bool)
    if not mask.any():
        return mask.copy()
    if kind == "eroded":
        eroded = cv2.erode(image, _disc(radius), borderValue=0).astype(bool)
        if eroded.any():
            return eroded
        distance = cv2.distanceTransform(image, cv2.DIST_L2, 5)
        kept = np.zeros_like(mask)
        kept[np.unravel_index(int(np.argmax(distance)), mask.shape)] = True
        return kept
    rng = np.random.default_rng(seed)
    holed = image.copy()
    target = int(round(mask.sum() * (1.0 - hole_fraction)))
    rows, cols = np.nonzero(mask)
    while holed.sum() > target:
        k = int(rng.integers(len(rows)))
        cv2.circle(holed, (int(cols[k]), int(rows[k])), radius, 0, thickness=-1)
    return holed.astype(bool)
