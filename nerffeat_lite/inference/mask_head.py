"""The mask the pipeline takes from the U-Net's mask head: positive logits, largest component.

The head scores every pixel on its own, so besides the object it can fire on a patch of background
clutter whose colours resemble the object's (on the gadget's clean test crops such blobs hold most
of the wrong pixels far from the outline). The object in a clean view is one connected region:
inference keeps the largest 8-connected component of the positive logits
(`nerffeat_lite.inference.estimator`), and `nerffeat_lite.stage2.evaluate` scores the same mask,
beside the raw
``logit > 0``. On an occluded view the largest component can drop the object's part beyond the
occluder.
"""

from __future__ import annotations

import cv2
import numpy as np

from nerffeat_lite.geometry.crops import SquareCrop

__all__ = ["head_mask", "largest_component", "uncrop_mask"]


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of an ``(H, W)`` boolean mask (empty stays empty)."""
    if mask.ndim != 2:
        raise ValueError(f"mask must have shape (H, W), got {mask.shape}")
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=8
    )
    if count <= 1:
        return np.zeros(mask.shape, dtype=bool)
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == biggest


def head_mask(logits: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: the largest component of ``logits > 0`` for ``(H, W)`` mask logits."""
    return largest_component(np.asarray(logits) > 0)


def uncrop_mask(mask_in_crop: np.ndarray, crop: SquareCrop, shape: tuple[int, int]) -> np.ndarray:
    """A ``(size, size)`` crop mask resampled back onto the ``(H, W)`` source image (nearest)."""
    return cv2.warpAffine(
        mask_in_crop.astype(np.uint8),
        crop.matrix[:2],
        (shape[1], shape[0]),
        flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
    ).astype(bool)
