"""Distance along the viewing ray from the silhouette: an RGB-only correction of a PnP pose.

PnP on a small object is least sure of the distance: its matches span a few dozen pixels, and a
depth error of a few per cent moves them by less than their noise. Moving the object to ``s``
times its distance along the ray through its origin shrinks its image by about ``1 / s`` around
that origin's projection (exact for a flat object facing the camera, within the object's depth
over its distance otherwise). So the NeRF's silhouette is rendered once at the PnP pose, scaled
by ``1 / s`` for a range of ``s``, and the ``s`` whose silhouette overlaps the image's mask best
(IoU) scales the translation. No depth sensor and no training are needed; it is an addition to
the paper, whose RGB results use the PnP pose as is.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["best_distance_scale", "distance_factors", "scaled_silhouettes"]


def distance_factors(max_change: float, step: float = 0.01) -> np.ndarray:
    """``(2 n + 1,)`` distance factors from ``1 / (1 + max_change)`` to ``1 + max_change``,
    evenly spaced in log by at most ``step`` (about ``step`` relative), 1 in the middle.

    Args:
        max_change: largest relative change of the distance, ``>= 0`` (0 gives ``[1.0]``).
        step: largest log-spacing between neighbouring factors, ``> 0``.
    """
    if max_change < 0 or step <= 0:
        raise ValueError(f"need max_change >= 0 and step > 0, got {max_change}, {step}")
    log_range = np.log1p(max_change)
    n = int(np.ceil(log_range / step))
    return np.exp(np.linspace(-log_range, log_range, 2 * n + 1))


def scaled_silhouettes(
    silhouette: np.ndarray, centre: tuple[float, float], scales: np.ndarray
) -> np.ndarray:
    """The silhouette as it would look with the object ``s`` times as far, for each ``s``.

    Args:
        silhouette: ``(H, W)`` float opacity in [0, 1] rendered at the pose.
        centre: ``(u, v)`` pixel the object's origin projects to (the fixed point).
        scales: ``(S,)`` positive distance factors.

    Returns:
        ``(S, H, W)`` float32: the silhouette scaled by ``1 / s`` about ``centre`` (bilinear).
    """
    silhouette = np.asarray(silhouette, dtype=np.float32)
    if silhouette.ndim != 2:
        raise ValueError(f"silhouette must be (H, W), got {silhouette.shape}")
    scales = np.asarray(scales, dtype=np.float64)
    if scales.ndim != 1 or not (scales > 0).all():
        raise ValueError(f"scales must be a 1-D array of positive factors, got {scales}")
    height, width = silhouette.shape
    u, v = centre
    out = np.empty((len(scales), height, width), dtype=np.float32)
    for i, s in enumerate(scales):
        zoom = 1.0 / s
        affine = np.array([[zoom, 0.0, u * (1 - zoom)], [0.0, zoom, v * (1 - zoom)]])
        out[i] = cv2.warpAffine(
            silhouette, affine, (width, height), flags=cv2.INTER_LINEAR, borderValue=0.0
        )
    return out


def best_distance_scale(
    silhouette: np.ndarray, mask: np.ndarray, centre: tuple[float, float], scales: np.ndarray
) -> tuple[float, float]:
    """The distance factor whose scaled silhouette (above 0.5) has the largest IoU with the mask.

    Ties go to the factor nearest 1 (the PnP distance).

    Args:
        silhouette: ``(H, W)`` float opacity rendered at the pose.
        mask: ``(H, W)`` bool object mask in the same pixels.
        centre: ``(u, v)`` projection of the object's origin.
        scales: ``(S,)`` candidate factors (include 1 to allow no change).

    Returns:
        ``(s, iou)``: the factor (multiply the translation by it) and its IoU.
    """
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != np.shape(silhouette):
        raise ValueError(f"mask {mask.shape} and silhouette {np.shape(silhouette)} differ")
    shapes = scaled_silhouettes(silhouette, centre, scales) > 0.5
    intersection = (shapes & mask).sum(axis=(1, 2))
    union = (shapes | mask).sum(axis=(1, 2))
    ious = intersection / np.maximum(union, 1)
    scales = np.asarray(scales, dtype=np.float64)
    best = np.flatnonzero(ious == ious.max())
    pick = best[np.argmin(np.abs(np.log(scales[best])))]
    return float(scales[pick]), float(ious[pick])
