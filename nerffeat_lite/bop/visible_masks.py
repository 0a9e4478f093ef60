"""Each image's one visible-mask file, found without reading ``scene_gt.json``.

Mask files are named ``{im_id:06d}_{gt_index:06d}.png`` after the instance's index in
``scene_gt.json``, which prediction must not read; so each image must have exactly one mask
file, taken to be the object's. Only file names are listed here; `validate` decodes them.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from .errors import BopError
from .reader import BopFrame

__all__ = ["with_visible_masks"]

_MASK_NAME = re.compile(r"^(\d{6})_(\d{6})\.png$")


def with_visible_masks(frames: Sequence[BopFrame]) -> list[BopFrame]:
    """The frames with the one ``mask_visib`` file of their image attached.

    Raises:
        BopError: for a missing ``mask_visib`` folder, an image without a mask file, or one with
            several (one object per image is needed).
    """
    listings: dict[Path, dict[int, list[str]]] = {}
    result = []
    for frame in frames:
        folder = frame.rgb_path.parent.parent / "mask_visib"
        if folder not in listings:
            if not folder.is_dir():
                raise BopError(folder, "missing folder (--mask gt reads the visible masks)")
            names: dict[int, list[str]] = defaultdict(list)
            for entry in os.scandir(folder):
                match = _MASK_NAME.match(entry.name)
                if match:
                    names[int(match.group(1))].append(entry.name)
            listings[folder] = names
        found = sorted(listings[folder].get(frame.im_id, []))
        if not found:
            raise BopError(
                folder / f"{frame.im_id:06d}_*.png", "missing file (--mask gt needs one per image)"
            )
        if len(found) > 1:
            raise BopError(
                folder,
                f"image {frame.im_id} has {len(found)} mask files ({', '.join(found)}); "
                "--mask gt needs one object per image, since without scene_gt.json the "
                "object's instance is unknown (use --mask predicted)",
            )
        gt_index = int(_MASK_NAME.match(found[0]).group(2))
        result.append(
            dataclasses.replace(frame, gt_index=gt_index, mask_visib_path=folder / found[0])
        )
    return result
