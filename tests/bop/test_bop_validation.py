"""validate: every required image of the frames decodes, and their sizes agree."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from nerffeat_lite.bop import BopDataset, BopError, validate


def test_truncated_png(bop, assert_bop_error):
    path = bop.scene_dir(2) / "rgb" / "000002.png"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    frames = BopDataset(bop.root).frames()  # existence only
    with pytest.raises(BopError) as error:
        validate(frames)
    assert_bop_error(error, path, "cannot decode")


def test_truncated_mask(bop, assert_bop_error):
    path = bop.scene_dir(1) / "mask_visib" / "000003_000001.png"
    path.write_bytes(path.read_bytes()[:-12])
    with pytest.raises(BopError) as error:
        validate(BopDataset(bop.root).frames())
    assert_bop_error(error, path, "cannot decode")


def test_mask_of_another_size(bop, assert_bop_error):
    path = bop.scene_dir(2) / "mask_visib" / "000002_000001.png"
    assert cv2.imwrite(str(path), np.zeros((24, 31), np.uint8))
    with pytest.raises(BopError) as error:
        validate(BopDataset(bop.root).frames())
    assert_bop_error(error, path, "24x31", "24x32", "000002.png")


def test_depth_not_uint16(bop, assert_bop_error):
    path = bop.scene_dir(1) / "depth" / "000001.png"
    assert cv2.imwrite(str(path), np.zeros((24, 32), np.uint8))
    frames = BopDataset(bop.root).frames(require=("rgb", "depth"))
    validate(frames, require=("rgb",))
    with pytest.raises(BopError) as error:
        validate(frames, require=("rgb", "depth"))
    assert_bop_error(error, path, "uint16")
