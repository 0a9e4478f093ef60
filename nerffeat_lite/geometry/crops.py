"""Square object crops with the intrinsics updated, for any source image size.

A crop is the similarity ``S`` that maps source pixels to crop pixels (integer pixel centres on
both sides): scale ``a = R / side`` and ``u' = a (u - c_u) + (R - 1) / 2``. The source window
``[c - side/2, c + side/2]`` (pixel edges) lands exactly on the crop's edges ``[-0.5, R - 0.5]``.
Projection commutes with it: ``K' = S K``, so rays and projections in the crop use ``K'``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["SquareCrop", "crop_image", "crop_mask", "square_crop_around_mask"]


@dataclass(frozen=True)
class SquareCrop:
    """A square window of a source image resampled to ``size x size`` pixels.

    Attributes:
        center: ``(c_u, c_v)`` window centre in source pixels.
        side: window side in source pixels.
        size: output side ``R`` in pixels.
    """

    center: tuple[float, float]
    side: float
    size: int

    def __post_init__(self) -> None:
        if self.side <= 0 or self.size <= 0:
            raise ValueError(f"crop side and size must be positive, got {self.side}, {self.size}")

    @property
    def matrix(self) -> np.ndarray:
        """``(3, 3)`` matrix ``S`` mapping homogeneous source pixels to crop pixels."""
        scale = self.size / self.side
        offset = (self.size - 1) / 2.0
        return np.array(
            [
                [scale, 0.0, offset - scale * self.center[0]],
                [0.0, scale, offset - scale * self.center[1]],
                [0.0, 0.0, 1.0],
            ]
        )

    def intrinsics(self, K: np.ndarray) -> np.ndarray:
        """The crop's intrinsics ``K' = S K`` for source intrinsics ``K (3, 3)``."""
        return self.matrix @ np.asarray(K, dtype=np.float64)


def square_crop_around_mask(mask: np.ndarray, size: int, margin: float = 1.2) -> SquareCrop:
    """The square crop centred on a mask's bounding box, ``margin`` times its longer side.

    Args:
        mask: ``(H, W)`` boolean object mask (at least one pixel set).
        size: output side in pixels.
        margin: window side divided by the box's longer side (>= 1 leaves a border).

    Returns:
        The crop. The window may extend past the image border; `crop_image` pads with zeros.
    """
    if mask.ndim != 2:
        raise ValueError(f"mask must have shape (H, W), got {mask.shape}")
    if margin <= 0:
        raise ValueError(f"margin must be positive, got {margin}")
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        raise ValueError("mask is empty: there is no object to crop around")
    center = ((cols[0] + cols[-1]) / 2.0, (rows[0] + rows[-1]) / 2.0)
    longer_side = max(cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1)
    return SquareCrop(center=center, side=float(longer_side * margin), size=size)


def crop_image(image: np.ndarray, crop: SquareCrop, nearest: bool = False) -> np.ndarray:
    """Resample an image into a crop (zeros outside the source).

    Args:
        image: ``(H, W)`` or ``(H, W, C)`` array (binary masks: `crop_mask`).
        crop: the crop.
        nearest: nearest-neighbour sampling (for depth and ids) instead of bilinear.

    Returns:
        ``(size, size)`` or ``(size, size, C)`` array of the input's dtype.
    """
    if image.ndim not in (2, 3):
        raise ValueError(f"image must have shape (H, W) or (H, W, C), got {image.shape}")
    flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    source = image.astype(np.uint8) if image.dtype == bool else image
    out = cv2.warpAffine(
        source, crop.matrix[:2], (crop.size, crop.size), flags=flags, borderValue=0
    )
    return out.astype(bool) if image.dtype == bool else out


def crop_mask(mask: np.ndarray, crop: SquareCrop) -> np.ndarray:
    """Resample a binary mask into a crop: the bilinear blend of its 0/1 values, above 0.5.

    A crop usually enlarges the object (a 40 px object fills most of a 64 px crop), and
    nearest-neighbour sampling then turns the mask's edge into steps of the source pixels;
    the blend's 0.5 level follows the edge between them, closer to the object's true silhouette
    (see docs/decisions.md).

    Args:
        mask: ``(H, W)`` bool (or 0/1) mask.
        crop: the crop.

    Returns:
        ``(size, size)`` bool mask.
    """
    if mask.ndim != 2:
        raise ValueError(f"mask must have shape (H, W), got {mask.shape}")
    return crop_image(mask.astype(np.float32), crop) > 0.5
