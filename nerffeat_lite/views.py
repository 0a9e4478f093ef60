"""Posed, segmented square crops of one object: what the stages train and evaluate on.

Training sees weak labels only: poses relative to the first training frame (the anchor; see
`nerffeat_lite.geometry.poses`). Evaluation views are expressed relative to the same anchor, so a
field
fitted in the anchor frame can render them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from nerffeat_lite.bop import BopDataset, BopError, load_depth, load_mask, load_rgb, validate
from nerffeat_lite.geometry.cameras import invert_pose
from nerffeat_lite.geometry.crops import crop_image, crop_mask, square_crop_around_mask
from nerffeat_lite.geometry.poses import relative_to_anchor

__all__ = ["PosedViews", "load_views"]


@dataclass
class PosedViews:
    """``N`` square crops of one object with their cameras.

    Attributes:
        images: ``(N, R, R, 3)`` float32 RGB in [0, 1], segmented (zero outside the mask) unless
            loaded with ``segment=False``.
        masks: ``(N, R, R)`` bool visible-object masks.
        K: ``(N, 3, 3)`` float64 crop intrinsics (``K' = S K``).
        world_to_camera: ``(N, 4, 4)`` float64 poses from the anchor camera frame (mm) to each
            camera: the weak labels.
        anchor: ``(4, 4)`` float64 object-to-camera pose of the anchor frame (mm).
        depths: ``(N, R, R)`` float32 camera depth in mm (0 where unknown), or None.
        im_ids: image id of each view.
    """

    images: torch.Tensor
    masks: torch.Tensor
    K: torch.Tensor
    world_to_camera: torch.Tensor
    anchor: torch.Tensor
    depths: torch.Tensor | None
    im_ids: list[int]

    def __len__(self) -> int:
        return self.images.shape[0]

    def subset(self, index: list[int]) -> PosedViews:
        """The views at the given positions (same anchor)."""
        return dataclasses.replace(
            self,
            images=self.images[index],
            masks=self.masks[index],
            K=self.K[index],
            world_to_camera=self.world_to_camera[index],
            depths=None if self.depths is None else self.depths[index],
            im_ids=[self.im_ids[i] for i in index],
        )


def load_views(
    root: str | Path,
    obj_id: int,
    crop_size: int,
    split: str = "train",
    anchor: torch.Tensor | None = None,
    with_depth: bool = False,
    min_visib_fract: float = 0.0,
    margin: float = 1.2,
    segment: bool = True,
    mask_transform: Callable[[np.ndarray, int], np.ndarray] | None = None,
) -> PosedViews:
    """Read, validate and crop the views of one object from a BOP split.

    Args:
        root: BOP dataset folder.
        obj_id: object id.
        crop_size: side ``R`` of the square crops, pixels.
        split: split folder (``train`` for fitting, ``test`` for evaluation).
        anchor: ``(4, 4)`` anchor pose to express poses against; None makes the first view of the
            split the anchor (training).
        with_depth: also load depth crops (evaluation).
        min_visib_fract: skip views whose object is less visible than this (evaluation on clean
            views uses e.g. 0.95).
        margin: crop side over the mask box's longer side.
        segment: zero the image outside the mask (stage 1 and stage-2 training); False keeps
            the background, as a CNN sees a test image.
        mask_transform: applied to each full-size visible mask as ``mask_transform(mask, im_id)``
            before anything uses it (crop box, segmentation, mask labels), e.g. the segmentation
            errors of `nerffeat_lite.experiments.mask_errors`.

    Returns:
        `PosedViews`. Raises `nerffeat_lite.bop.BopError` for bad input files.
    """
    require = ("rgb", "mask_visib", "depth") if with_depth else ("rgb", "mask_visib")
    frames = BopDataset(root, split).frames(obj_id=obj_id, require=require)
    frames = [f for f in frames if f.visib_fract is None or f.visib_fract >= min_visib_fract]
    if not frames:
        raise ValueError(
            f"no views of obj_id {obj_id} in {root}/{split} with the requested visibility"
        )
    validate(frames, require=require)
    images, masks, intrinsics, depths = [], [], [], []
    for frame in frames:
        mask = load_mask(frame.mask_visib_path)
        if mask_transform is not None:
            mask = mask_transform(mask, frame.im_id)
        if not mask.any():
            raise BopError(frame.mask_visib_path, "mask is empty: the object is not visible")
        crop = square_crop_around_mask(mask, size=crop_size, margin=margin)
        mask_crop = crop_mask(mask, crop)
        rgb = load_rgb(frame.rgb_path)
        if segment:
            # Segment, resample, segment again: no background colour bleeds into the object's
            # edge pixels (they blend towards black, as renders do); outside the mask is 0.
            image = crop_image(rgb * mask[..., None], crop) * mask_crop[..., None]
        else:
            image = crop_image(rgb, crop)
        images.append(image.astype(np.float32) / 255.0)
        masks.append(mask_crop)
        intrinsics.append(crop.intrinsics(frame.K))
        if with_depth:
            depth = load_depth(frame.depth_path, frame.depth_scale)
            depths.append(crop_image(depth, crop, nearest=True) * mask_crop)
    absolute = torch.tensor(np.stack([f.T_m2c for f in frames]))
    if anchor is None:
        relative, anchor = relative_to_anchor(absolute)
    else:
        relative = absolute @ invert_pose(anchor[None])
    return PosedViews(
        images=torch.from_numpy(np.stack(images)),
        masks=torch.from_numpy(np.stack(masks)),
        K=torch.from_numpy(np.stack(intrinsics)),
        world_to_camera=relative,
        anchor=anchor,
        depths=torch.from_numpy(np.stack(depths)) if with_depth else None,
        im_ids=[f.im_id for f in frames],
    )
