"""Loading the images of a BOP dataset: rgb, depth and masks, with one-line errors.

All loaders decode the whole file (OpenCV), so a truncated or corrupt image raises
:class:`BopError` naming the file instead of returning a partial image.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from .errors import BopError

__all__ = ["load_depth", "load_mask", "load_rgb"]


def _decode(path: str | os.PathLike[str], flags: int) -> np.ndarray:
    """Read and decode an image file with ``cv2.imdecode(bytes, flags)``.

    Args:
        path: The image file.
        flags: OpenCV ``IMREAD_*`` flags.

    Returns:
        The decoded image as OpenCV returns it (BGR channel order for colour).

    Raises:
        BopError: If the file is missing, unreadable, truncated or not an image.
    """
    path = Path(path)
    if not path.is_file():
        raise BopError(path, "missing file")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as err:
        raise BopError(path, f"cannot read file ({err.strerror})") from err
    image = cv2.imdecode(data, flags) if data.size else None
    if image is None:
        raise BopError(path, "cannot decode image (truncated, corrupt or not an image)")
    return image


def load_rgb(path: str | os.PathLike[str]) -> np.ndarray:
    """Load a colour image (PNG or JPEG) in RGB channel order.

    Grey images are expanded to three channels; 16-bit images are scaled to 8 bits (OpenCV
    ``IMREAD_COLOR``).

    Args:
        path: The image file.

    Returns:
        (H, W, 3) uint8 array, RGB.

    Raises:
        BopError: If the file is missing or cannot be decoded.
    """
    return cv2.cvtColor(_decode(path, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def load_mask(path: str | os.PathLike[str]) -> np.ndarray:
    """Load a BOP mask (single-channel 8-bit image, 0 outside and 255 inside the object).

    Args:
        path: The mask file, e.g. ``<scene>/mask_visib/000012_000000.png``.

    Returns:
        (H, W) bool array, True inside the object.

    Raises:
        BopError: If the file is missing, cannot be decoded, is not single-channel uint8, or has
            values other than 0 and 255.
    """
    mask = _decode(path, cv2.IMREAD_UNCHANGED)
    if mask.ndim != 2 or mask.dtype != np.uint8:
        raise BopError(
            path, f"mask must be a single-channel uint8 image, got {mask.dtype} {mask.shape}"
        )
    bad = (mask != 0) & (mask != 255)
    if bad.any():
        raise BopError(path, f"mask values must be 0 or 255, found {int(mask[bad][0])}")
    return mask == 255


def load_depth(path: str | os.PathLike[str], depth_scale: float) -> np.ndarray:
    """Load a BOP depth image in millimetres: ``depth_mm = value * depth_scale``.

    Args:
        path: The depth file (single-channel uint16 PNG), e.g. ``<scene>/depth/000012.png``.
        depth_scale: Millimetres per stored unit, from ``scene_camera.json`` (e.g. 1.0 or 0.1).

    Returns:
        (H, W) float32 array, mm; 0 where the sensor has no measurement.

    Raises:
        BopError: If ``depth_scale`` is not a positive finite number, or the file is missing,
            cannot be decoded or is not single-channel uint16.
    """
    if isinstance(depth_scale, bool) or not isinstance(depth_scale, int | float | np.floating):
        raise BopError(path, f"depth_scale must be a number, got {depth_scale!r}")
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise BopError(path, f"depth_scale must be positive and finite, got {depth_scale!r}")
    depth = _decode(path, cv2.IMREAD_UNCHANGED)
    if depth.ndim != 2 or depth.dtype != np.uint16:
        raise BopError(
            path, f"depth must be a single-channel uint16 image, got {depth.dtype} {depth.shape}"
        )
    return (depth * float(depth_scale)).astype(np.float32)
