"""The feature cloud in the dataset's object frame, where PnP returns object-to-camera poses."""

from __future__ import annotations

import numpy as np
import torch

from nerffeat_lite.geometry.cameras import invert_pose
from nerffeat_lite.stage1.train import Stage1Model

__all__ = ["object_points"]


def object_points(stage1: Stage1Model, normalised: torch.Tensor) -> np.ndarray:
    """``(N, 3)`` points of the NeRF's normalised frame -> ``(N, 3)`` dataset object frame (mm).

    Normalised -> anchor camera frame by the estimated bounds, then -> object frame by the anchor's
    label: ``x_obj = T_0^-1 x_anchor``."""
    anchor_points = torch.as_tensor(stage1.bounds.from_normalised(normalised.detach().double()))
    object_from_anchor = invert_pose(stage1.anchor[None].double())[0]
    return (anchor_points @ object_from_anchor[:3, :3].T + object_from_anchor[:3, 3]).numpy()
