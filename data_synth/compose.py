"""Composite a rendered object over a background, optionally behind a flat occluder.

Depth follows the same layering: a fronto-parallel background plane behind the object, the
object's rendered depth on its silhouette, the occluder's constant depth where it covers.

Example:
    >>> import numpy as np
    >>> from data_synth.renderer import RenderedView
    >>> view = RenderedView(np.ones((4, 4, 3)), np.full((4, 4), 500.0), np.ones((4, 4), bool))
    >>> frame = compose(view, np.zeros((4, 4, 3)), background_depth_mm=750.0)
    >>> int(frame.rgb[0, 0, 0]), float(frame.depth[0, 0]), bool(frame.mask_visib.all())
    (255, 500.0, True)
"""

from dataclasses import dataclass

import numpy as np

from data_synth.backgrounds import Occluder
from data_synth.renderer import RenderedView

# The background plane stands this far (mm) behind the object origin.
BACKGROUND_OFFSET_MM = 250.0


@dataclass
class Frame:
    """One finished image with its ground truth.

    Attributes:
        rgb: Colour, shape ``(H, W, 3)``, uint8, RGB order.
        depth: Camera depth, shape ``(H, W)``, float64, in mm (every pixel valid).
        mask: Full object silhouette, shape ``(H, W)``, bool.
        mask_visib: Visible part of the silhouette, shape ``(H, W)``, bool.
    """

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    mask_visib: np.ndarray


def compose(
    view: RenderedView,
    background: np.ndarray,
    background_depth_mm: float,
    occluder: Occluder | None = None,
) -> Frame:
    """Layer background, object and occluder into one frame.

    Args:
        view: Rendered object, images of shape ``(H, W, ...)``.
        background: Background colour, shape ``(H, W, 3)``, float in [0, 1].
        background_depth_mm: Depth of the background plane, in mm; behind the object.
        occluder: Optional flat occluder in front of the object.

    Returns:
        The composited ``Frame``.
    """
    height, width = view.mask.shape
    if background.shape != (height, width, 3):
        raise ValueError(f"background must have shape {(height, width, 3)}, got {background.shape}")
    if view.mask.any() and background_depth_mm <= view.depth[view.mask].max():
        raise ValueError("background_depth_mm must lie behind the object")

    rgb = np.where(view.mask[..., None], view.rgb, background)
    depth = np.where(view.mask, view.depth, background_depth_mm)
    mask_visib = view.mask.copy()
    if occluder is not None:
        if occluder.mask.shape != view.mask.shape:
            raise ValueError(f"occluder mask {occluder.mask.shape} must match {view.mask.shape}")
        rgb = np.where(occluder.mask[..., None], occluder.rgb, rgb)
        depth = np.where(occluder.mask, occluder.depth_mm, depth)
        mask_visib &= ~occluder.mask
    rgb8 = np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
    return Frame(rgb=rgb8, depth=depth, mask=view.mask.copy(), mask_visib=mask_visib)
