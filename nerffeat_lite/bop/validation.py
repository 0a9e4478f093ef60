"""Checking the images of BOP frames up front: every required file decodes and sizes agree."""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .errors import BopError
from .images import load_depth, load_mask, load_rgb
from .reader import _MASK_KINDS, BopFrame, _required

__all__ = ["validate"]


def _frame_path(frame: BopFrame, kind: str) -> Path:
    """Return the ``kind`` file of ``frame``, raising BopError when the frame has none."""
    path = getattr(frame, f"{kind}_path")
    if path is None:
        where = f"image {frame.im_id}"
        if frame.gt_index is not None:
            where += f", instance {frame.gt_index}"
        raise BopError(frame.rgb_path.parent.parent / kind, f"no {kind} file for {where}")
    return path


def _check_image(frames: Sequence[BopFrame], require: Sequence[str] | None) -> None:
    """Decode the required files of the frames of one image; check their sizes agree."""
    first = frames[0]
    kinds = _required(require, first.gt_index is not None)
    sizes = []  # (path, (height, width)) of every decoded file
    if "rgb" in kinds:
        sizes.append((first.rgb_path, load_rgb(first.rgb_path).shape[:2]))
    if "depth" in kinds:
        path = _frame_path(first, "depth")
        sizes.append((path, load_depth(path, first.depth_scale).shape))
    for frame in frames:
        frame_kinds = _required(require, frame.gt_index is not None)
        for kind in (kind for kind in _MASK_KINDS if kind in frame_kinds):
            path = _frame_path(frame, kind)
            sizes.append((path, load_mask(path).shape))
    for path, size in sizes[1:]:
        if size != sizes[0][1]:
            raise BopError(
                path,
                f"image is {size[0]}x{size[1]} (height x width) but {sizes[0][0]} is "
                f"{sizes[0][1][0]}x{sizes[0][1][1]}",
            )


def validate(frames: Sequence[BopFrame], require: Sequence[str] | None = None) -> None:
    """Decode every required image of ``frames`` up front and check that sizes agree.

    Each distinct image is decoded once (in parallel threads; OpenCV releases the GIL), then its
    masks. Decoding is the whole cost, a few milliseconds per 640x480 PNG, so a thousand frames
    take seconds.

    Args:
        frames: Frames from :meth:`.reader.BopDataset.frames`.
        require: Image kinds to check (of :data:`.reader.KINDS`); None as in
            :meth:`.reader.BopDataset.frames` (rgb and mask_visib for frames with ground truth,
            rgb for frames without).

    Raises:
        BopError: For the first bad file in frame order: missing, truncated or undecodable,
            a mask not 0/255 single-channel or a depth not uint16, or a mask or depth whose
            height and width differ from the rgb image's.
        TypeError: If an item of ``frames`` is not a :class:`BopFrame`.
        ValueError: For an unknown kind in ``require``.
    """
    groups: dict[Path, list[BopFrame]] = {}
    for frame in frames:
        if not isinstance(frame, BopFrame):
            raise TypeError(f"frames must hold BopFrame items, got {type(frame).__name__}")
        _required(require, frame.gt_index is not None)
        groups.setdefault(frame.rgb_path, []).append(frame)
    workers = min(8, os.cpu_count() or 1)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_check_image, group, require) for group in groups.values()]
        try:
            for future in futures:
                future.result()
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
